"""Shared touch-target selection (exploration.choose_touch) and geometric S2 on a seen object."""

import numpy as np
import pytest
import trimesh
from pydrake.math import RigidTransform

from vhdrake import exploration as ex
from vhdrake import objects
from vhdrake.experiments.metrics import surface_error
from vhdrake.exploration.visuo_haptic import TouchPlanParams, explore_geometric, plan_touch
from vhdrake.station.grasp_scene import visible_points
from vhdrake.surface.estimate import GpisParams, estimate_surface

CAMERA = np.array([-0.5, 0.0, 0.45])  # m, W: in front of and above the object


def _box_scene(size=(0.06, 0.08, 0.1)):
    obj = objects.load("box", size=list(size))
    X_WO = RigidTransform([0.0, 0.0, size[2] / 2])  # resting on the plane z = 0
    mesh_W = obj.mesh.copy()
    mesh_W.apply_transform(X_WO.GetAsMatrix4())
    vp, vn = visible_points(mesh_W, CAMERA, 100, rng=0, min_height=0.003)
    return obj, X_WO, mesh_W, vp, vn


def test_rules_drop_taboo_and_front_candidates():
    rules = ex.CandidateRules()
    obs_p, obs_n = np.array([[0.0, 0.0, 0.0]]), np.array([[0.0, 0.0, 1.0]])
    pts = np.array(
        [
            [0.02, 0.0, 0.02],  # 2 cm in front of the contact's tangent plane: a phantom sheet
            [0.02, 0.0, -0.01],  # behind it: plausible
            [0.10, 0.0, 0.03],  # in front, but beyond front_radius
            [0.0, 0.03, -0.005],  # behind, but next to a missed target
        ]
    )
    keep = ex.valid_candidates(pts, np.zeros_like(pts), obs_p, obs_n, [[0.0, 0.035, 0.0]], rules)
    np.testing.assert_array_equal(keep, [False, True, True, False])
    for bad in (dict(min_psi1=1.0), dict(taboo_radius=-0.01), dict(front_radius=np.nan)):
        with pytest.raises(ValueError, match=next(iter(bad))):
            ex.CandidateRules(**bad)
    off = ex.CandidateRules(front_tolerance=None, taboo_radius=0.0)
    assert ex.valid_candidates(pts, pts, obs_p, obs_n, [[0.0, 0.035, 0.0]], off).all()


def test_informative_candidates_follow_psi1():
    pts = np.array([[0.01, 0, 0], [0.019, 0, 0], [0.021, 0, 0], [0.05, 0, 0]])
    keep = ex.informative_candidates(pts, np.zeros((1, 3)), sigma1=0.03, min_psi1=0.36)
    # Ψ1 = 1 − exp(−d²/σ1²) reaches 0.36 at d = 2.0 cm.
    np.testing.assert_array_equal(keep, [False, False, True, True])
    assert ex.informative_candidates(pts, np.zeros((1, 3)), 0.03, None).all()


def test_choose_touch_skips_explored_surface_and_honours_accept():
    rng = np.random.default_rng(0)
    n = rng.normal(size=(12, 3))
    n[:, 2] = np.abs(n[:, 2]) + 0.5  # contacts on the upper cap of a 5 cm sphere
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    C = 0.05 * n
    est = estimate_surface(np.empty((0, 3)), np.empty((0, 3)), C, n, GpisParams(radius_min=0.1))
    r = C[0] + 0.005 * n[0]
    R = ex.align_z(np.eye(3), n[0])
    box = np.array([C.min(axis=0) - 0.05, C.max(axis=0) + 0.05])
    kw = dict(igef=ex.IgefParams(), rules=ex.CandidateRules(), rng=rng)
    choice = ex.choose_touch("igef", est, C, n, r, R, -n[0], box, **kw)
    assert choice is not None
    assert np.min(np.linalg.norm(C - choice.target, axis=1)) >= 0.02 - 1e-9
    assert np.all(np.min(np.linalg.norm(choice.candidates[:, None] - C[None], axis=2), 1) >= 0.02)
    assert abs(np.linalg.norm(choice.normal) - 1.0) < 1e-9
    below = ex.choose_touch(
        "igef", est, C, n, r, R, -n[0], box, accept=lambda p, _: p[:, 2] < 0.0, **kw
    )
    assert below is not None and below.target[2] < 0.0  # only the lower half was acceptable
    none = ex.choose_touch(
        "gpv", est, C, n, r, R, -n[0], box, accept=lambda p, _: p[:, 2] > 1, **kw
    )
    assert none is None
    with pytest.raises(ValueError, match="strategy"):
        ex.choose_touch("best", est, C, n, r, R, -n[0], box, **kw)


def test_first_touch_lies_on_the_unseen_side():
    obj, X_WO, mesh_W, vp, vn = _box_scene()
    est = estimate_surface(vp, vn, np.empty((0, 3)), np.empty((0, 3)), GpisParams())
    params = TouchPlanParams()
    r = vp.mean(axis=0) + [0.0, 0.0, 0.3]
    plan = plan_touch(est, vp, vn, r, np.eye(3), params, support_z=0.0)
    assert plan is not None
    assert np.min(np.linalg.norm(vp - plan.target, axis=1)) >= 0.02 - 1e-9
    assert plan.target[2] > params.table_margin
    np.testing.assert_allclose(plan.direction, -plan.normal)
    np.testing.assert_allclose(
        plan.start, plan.target + (params.standoff + params.touch_radius) * plan.normal
    )
    # Unseen: the camera cannot see the target's face (it faces away from the camera or up).
    towards_camera = (CAMERA - plan.target) / np.linalg.norm(CAMERA - plan.target)
    seen_normals = vn @ towards_camera
    assert plan.normal @ towards_camera < np.median(seen_normals)


def test_plan_touch_approach_model_and_plan_check():
    obj, X_WO, mesh_W, vp, vn = _box_scene()
    est = estimate_surface(vp, vn, np.empty((0, 3)), np.empty((0, 3)), GpisParams())
    params = TouchPlanParams()
    r = vp.mean(axis=0) + [0.0, 0.0, 0.3]
    tilt = np.array([0.0, 0.0, -1.0])

    def downward(points, normals):  # reach model: only touches moving down at least 45°
        d = -normals + tilt
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return d, d[:, 2] < -np.sqrt(0.5)

    plan = plan_touch(est, vp, vn, r, np.eye(3), params, support_z=0.0, approach=downward)
    assert plan is not None and plan.direction[2] < -np.sqrt(0.5)
    np.testing.assert_allclose(
        plan.start,
        plan.target + params.touch_radius * plan.normal - params.standoff * plan.direction,
    )
    seen = []

    def second_only(p):  # a plan check (e.g. IK) that refuses the best-rated plan
        seen.append(p.target)
        return len(seen) == 2

    checked = plan_touch(est, vp, vn, r, np.eye(3), params, support_z=0.0, accept_plan=second_only)
    assert checked is not None and len(seen) == 2
    assert not np.allclose(seen[0], seen[1]) and np.allclose(checked.target, seen[1])
    refused = plan_touch(
        est, vp, vn, r, np.eye(3), params, support_z=0.0, accept_plan=lambda p: False
    )
    assert refused is None


def test_geometric_s2_touches_the_box_and_improves_the_estimate():
    obj, X_WO, mesh_W, vp, vn = _box_scene()
    gpis = GpisParams(support_z=0.0)
    camera_only = estimate_surface(vp, vn, np.empty((0, 3)), np.empty((0, 3)), gpis)
    res = explore_geometric(obj, X_WO, vp, vn, 3, gpis, support_z=0.0, rng=0)
    assert len(res.contacts) == 3
    assert 0 <= len(res.plans) - len(res.contacts) <= res.misses  # a miss may still touch
    P = np.array([c.p_W for c in res.contacts])
    depth = objects.signed_distance(obj, X_WO.inverse().multiply(P.T).T)
    np.testing.assert_allclose(depth, 0.0, atol=1e-3)  # on the true surface
    assert res.estimate.num_contacts == 3
    truth = trimesh.Trimesh(mesh_W.vertices, mesh_W.faces)
    before = surface_error(camera_only.mesh, truth).rmse
    after = surface_error(res.estimate.mesh, truth).rmse
    assert after < before


def test_geometric_s2_bad_input():
    obj, X_WO, _, vp, vn = _box_scene()
    with pytest.raises(ValueError, match="visual_p"):
        explore_geometric(obj, X_WO, np.empty((0, 3)), np.empty((0, 3)), 1, GpisParams())
    with pytest.raises(ValueError, match="num_touches"):
        explore_geometric(obj, X_WO, vp, vn, -1, GpisParams())
    with pytest.raises(ValueError, match="standoff"):
        TouchPlanParams(standoff=0.0)
    with pytest.raises(ValueError, match="strategy"):
        TouchPlanParams(strategy="closest")


def test_sense_scene_sees_and_touches_the_object_not_the_robot():
    from vhdrake.station.grasp_scene import sense_scene

    scene = sense_scene("057_racquetball", 4.0, rng=0)
    X_OW = np.linalg.inv(scene.X_WO)
    for points in (scene.visual_points, scene.contact_points):
        p_O = points @ X_OW[:3, :3].T + X_OW[:3, 3]
        assert np.all(np.abs(objects.signed_distance(scene.object_model, p_O)) < 0.005)
    assert len(scene.visual_points) >= 80 and len(scene.contact_points) == 1


def test_look_at_from_the_sensing_pose_sees_the_top_of_a_tall_object():
    """The nominal posture's camera is nearer than its 0.35 m minimum depth to the top of the
    0.24 m pitcher (the top 9 cm were lost); the sensing pose (torso raised) sees all of it."""
    from vhdrake.station.grasp_scene import SENSING_JOINTS, look_at

    gaps = []  # true top height − highest visual point, m
    for pose in (SENSING_JOINTS, {}):
        cloud, X_WO, table_z = look_at("019_pitcher_base", joint_positions=pose)
        assert cloud.status == "ok"
        obj = objects.load("019_pitcher_base", collision="convex_hull")
        true_top = X_WO.multiply(obj.mesh.vertices.T).T[:, 2].max()
        gaps.append(true_top - cloud.points[:, 2].max())
    assert gaps[0] < 0.01 and gaps[1] > 0.05
