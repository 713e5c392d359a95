"""S2 with free space: targets the camera saw as empty are skipped, misses teach the estimate,
missed targets stay taboo, flat objects keep targets (vhdrake.exploration.visuo_haptic)."""

import numpy as np
import pytest
import trimesh
from pydrake.math import RigidTransform

from vhdrake import objects
from vhdrake.exploration.candidates import candidate_surface
from vhdrake.exploration.geometric_touch import swept_centres
from vhdrake.exploration.visuo_haptic import TouchPlanParams, explore_geometric, plan_touch
from vhdrake.perception.free_space import DepthView
from vhdrake.station.grasp_scene import visible_points
from vhdrake.surface.estimate import GpisParams, estimate_surface

CAMERA = np.array([-0.5, 0.0, 0.45])  # m, W: in front of and above the object
EMPTY = np.empty((0, 3))


def _box(size):
    obj = objects.load("box", size=list(size))
    X_WO = RigidTransform([0.0, 0.0, size[2] / 2])  # resting on the plane z = 0
    mesh_W = obj.mesh.copy()
    mesh_W.apply_transform(X_WO.GetAsMatrix4())
    return obj, X_WO, mesh_W


def _rendered_view(mesh_W, camera=CAMERA, width=96, height=72, f=90.0) -> DepthView:
    """A synthetic depth image of ``mesh_W`` on the plane z = 0 (ray cast with trimesh) from
    ``camera`` looking at the mesh's centre; Drake's camera frame (+z forward, +y down)."""
    scene = trimesh.util.concatenate(
        [
            mesh_W,
            trimesh.creation.box(
                [2.0, 2.0, 0.02], trimesh.transformations.translation_matrix([0, 0, -0.01])
            ),
        ]
    )
    z = mesh_W.centroid - camera
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    X_WC = np.eye(4)
    X_WC[:3, :3] = np.column_stack([x, y, z])
    X_WC[:3, 3] = camera
    K = np.array([[f, 0.0, (width - 1) / 2], [0.0, f, (height - 1) / 2], [0.0, 0.0, 1.0]])
    rows, cols = np.mgrid[0:height, 0:width]
    d_C = np.stack([(cols - K[0, 2]) / f, (rows - K[1, 2]) / f, np.ones_like(cols, float)], -1)
    d_W = d_C.reshape(-1, 3) @ X_WC[:3, :3].T
    hits, ray, _ = scene.ray.intersects_location(
        np.tile(camera, (len(d_W), 1)), d_W / np.linalg.norm(d_W, axis=1, keepdims=True)
    )
    depth = np.full(len(d_W), np.inf)
    z_hit = (hits - camera) @ z  # z-depth in C
    np.minimum.at(depth, ray, z_hit)
    return DepthView(depth=depth.reshape(height, width), K=K, X_WC=X_WC)


def _scene(size=(0.06, 0.08, 0.1)):
    obj, X_WO, mesh_W = _box(size)
    vp, vn = visible_points(mesh_W, CAMERA, 100, rng=0, min_height=0.003)
    return obj, X_WO, mesh_W, vp, vn


def test_rendered_view_sees_the_box_and_the_visual_points_are_not_free():
    _, _, mesh_W, vp, _ = _scene()
    view = _rendered_view(mesh_W)
    assert np.isfinite(view.depth).mean() > 0.9  # the plane fills most of the image
    assert view.seen_free(vp, 0.005).mean() < 0.05
    towards = (CAMERA - vp) / np.linalg.norm(CAMERA - vp, axis=1, keepdims=True)
    assert view.seen_free(vp + 0.03 * towards).all()  # 3 cm in front of what it saw


def test_plan_touch_skips_targets_the_camera_saw_as_empty():
    obj, X_WO, mesh_W, vp, vn = _scene()
    est = estimate_surface(vp, vn, EMPTY, EMPTY, GpisParams())
    r = vp.mean(axis=0) + [0.0, 0.0, 0.3]
    params = TouchPlanParams()
    view = _rendered_view(mesh_W)
    plan = plan_touch(est, vp, vn, r, np.eye(3), params, support_z=0.0, view=view)
    assert plan is not None
    # Every rated candidate lies where the camera saw no empty space.
    assert not view.seen_free(plan.choice.candidates, params.free_margin).any()
    off = TouchPlanParams(free_margin=None)
    unfiltered = plan_touch(est, vp, vn, r, np.eye(3), off, support_z=0.0, view=view)
    assert unfiltered is not None
    assert view.seen_free(unfiltered.choice.candidates, params.free_margin).any()
    # A camera that saw nothing at all up to 3.5 m leaves no target.
    blind = DepthView(depth=np.full((72, 96), np.inf), K=view.K, X_WC=view.X_WC)
    assert plan_touch(est, vp, vn, r, np.eye(3), params, support_z=0.0, view=blind) is None


def test_a_miss_teaches_the_estimate():
    # The camera saw a 6 × 8 × 10 cm box, but the object is 4 cm narrower behind: targets on
    # the unseen back are missed, and their paths become outside evidence.
    obj_seen, X_seen, _, vp, vn = _scene()
    obj, X_WO, _ = _box((0.02, 0.08, 0.1))
    X_WO = RigidTransform([-0.02, 0.0, 0.05])  # same front face as the seen box
    front = vp[:, 0] < -0.029  # only the points on the front face and not the top
    vp, vn = vp[front], vn[front]
    gpis = GpisParams(support_z=0.0)
    kw = dict(support_z=0.0, max_attempts=4, rng=0)
    learn = explore_geometric(obj, X_WO, vp, vn, 2, gpis, TouchPlanParams(), **kw)
    assert learn.misses >= 1 and len(learn.free_points) > 0
    X_OW = X_WO.inverse()
    outside = -objects.signed_distance(obj, X_OW.multiply(learn.free_points.T).T)
    assert np.all(outside >= TouchPlanParams().touch_radius - 1e-3)
    assert np.mean(learn.estimate.mean(learn.free_points) < 0) > 0.9  # the fit agrees
    plain = explore_geometric(
        obj, X_WO, vp, vn, 2, gpis, TouchPlanParams(learn_from_misses=False), **kw
    )
    assert len(plain.free_points) == 0
    # Outside evidence given by the caller (e.g. the camera's free space) enters every fit.
    given = explore_geometric(
        obj,
        X_WO,
        vp,
        vn,
        0,
        gpis,
        free_points=[[0.0, 0.0, 0.3]],
        free_distances=[0.2],
        support_z=0.0,
    )
    assert len(given.estimate.gpis.free_points) >= 1


def test_hard_taboo_and_the_fallback_gap():
    obj, X_WO, mesh_W, vp, vn = _scene()
    est = estimate_surface(vp, vn, EMPTY, EMPTY, GpisParams())
    r = vp.mean(axis=0) + [0.0, 0.0, 0.3]
    params = TouchPlanParams()
    first = plan_touch(est, vp, vn, r, np.eye(3), params, support_z=0.0)
    again = plan_touch(
        est, vp, vn, r, np.eye(3), params, support_z=0.0, failed_targets=[first.target]
    )
    assert np.linalg.norm(again.target - first.target) > params.rules.taboo_radius
    # Every candidate taboo: the fingertip rule lifts the taboo, the hard one gives up.
    everywhere, _ = candidate_surface(est, [vp.min(axis=0) - 0.1, vp.max(axis=0) + 0.1])
    soft = TouchPlanParams(hard_taboo=False)
    kw = dict(support_z=0.0, failed_targets=everywhere)
    assert plan_touch(est, vp, vn, r, np.eye(3), soft, **kw) is not None
    assert plan_touch(est, vp, vn, r, np.eye(3), params, **kw) is None

    # As on a flat object, where all of the unseen side lies within 2 cm of the seen top:
    # only candidates closer than 1.9 cm to a visual point are acceptable.
    def near(p, _):
        return np.min(np.linalg.norm(p[:, None] - vp[None], axis=2), axis=1) < 0.019

    strict = TouchPlanParams(fallback_gap=None)
    assert plan_touch(est, vp, vn, r, np.eye(3), strict, support_z=0.0, accept=near) is None
    flat = plan_touch(est, vp, vn, r, np.eye(3), params, support_z=0.0, accept=near)
    assert flat is not None
    gap = np.min(np.linalg.norm(vp - flat.target, axis=1))
    assert params.fallback_gap - 1e-9 <= gap < 0.019


def test_swept_centres_and_bad_params():
    c = swept_centres([0.0, 0.0, 0.0], [0.0, 0.0, -2.0], 0.1, 0.03)
    assert len(c) == 5 and np.allclose(c[[0, -1]], [[0, 0, 0], [0, 0, -0.1]])
    assert np.all(np.linalg.norm(np.diff(c, axis=0), axis=1) <= 0.03 + 1e-12)
    assert len(swept_centres([0, 0, 0], [1, 0, 0], 0.0)) == 1
    with pytest.raises(ValueError, match="travel"):
        swept_centres([0, 0, 0], [1, 0, 0], -1.0)
    with pytest.raises(ValueError, match="direction_W"):
        swept_centres([0, 0, 0], [0, 0, 0], 0.1)
    for bad in (dict(free_margin=-0.01), dict(fallback_gap=0.0), dict(free_path_spacing=0.0)):
        with pytest.raises(ValueError, match=next(iter(bad))):
            TouchPlanParams(**bad)


def test_view_teaches_where_the_estimate_lies_in_seen_free_space():
    from vhdrake.exploration.visuo_haptic import _seen_free_surface

    obj, X_WO, mesh_W, vp, vn = _scene((0.09, 0.07, 0.03))
    view = _rendered_view(mesh_W)
    est = estimate_surface(vp, vn, EMPTY, EMPTY, GpisParams())
    p, d = _seen_free_surface(est, view, 0.01, 0.0)
    assert len(p) > 0 and np.all(d > 0)
    assert view.seen_free(p, 0.01).all()
    assert np.all(-objects.signed_distance(obj, X_WO.inverse().multiply(p.T).T) >= d - 1e-3)
    taught = explore_geometric(
        obj,
        X_WO,
        vp,
        vn,
        1,
        GpisParams(support_z=0.0),
        TouchPlanParams(view_teaches=True),
        support_z=0.0,
        view=view,
        rng=0,
    )
    assert len(taught.estimate.gpis.free_points) >= len(taught.free_points)
