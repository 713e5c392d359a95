"""Grasp candidate planners (surface, skeleton), the curve skeleton, and the scene stand-ins."""

import numpy as np
import pytest
import trimesh

from vhdrake.core.transforms import pose_inverse
from vhdrake.grasping import candidates as candidates_module
from vhdrake.grasping import quality as q
from vhdrake.grasping.candidates import (
    PlannerParams,
    candidate_poses,
    curve_skeleton,
    plan_candidates,
    plan_skeleton,
    plan_surface,
)
from vhdrake.grasping.hand import HandModel
from vhdrake.grasping.sdf import MeshSdf
from vhdrake.station.grasp_scene import back_touch, make_scene, visible_points


@pytest.fixture(scope="module")
def hand():
    return HandModel()


def lying_cylinder():
    """A 3 cm radius, 16 cm long cylinder along world x at (0.5, 0, 0.9)."""
    m = trimesh.creation.cylinder(0.03, 0.16, sections=48)
    m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    m.apply_translation([0.5, 0.0, 0.9])
    return m


def test_skeleton_of_a_cylinder_is_its_axis():
    sk = curve_skeleton(lying_cylinder(), rng=0)
    assert len(sk.segments) >= 1
    a, b = sk.nodes[sk.segments[:, 0]], sk.nodes[sk.segments[:, 1]]
    d = b - a
    assert np.sum(np.linalg.norm(d, axis=1)) > 0.12  # most of the 16 cm length
    assert np.all(np.abs(d[:, 0]) / np.linalg.norm(d, axis=1) > 0.98)  # along x
    assert np.max(np.abs(sk.nodes[:, 1:] - [0.0, 0.9])) < 0.005  # on the axis
    assert len(sk.ends) == 2
    assert sorted(np.sign(sk.end_directions[:, 0])) == [-1.0, 1.0]


def test_skeleton_splits_an_l_shape_into_two_straight_parts():
    a = trimesh.creation.box((0.2, 0.03, 0.03))
    b = trimesh.creation.box((0.03, 0.03, 0.12))
    b.apply_translation([0.085, 0.0, 0.075])
    sk = curve_skeleton(trimesh.util.concatenate([a, b]), slice_width=0.01, rng=0)
    d = sk.nodes[sk.segments[:, 1]] - sk.nodes[sk.segments[:, 0]]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    assert len(sk.segments) >= 2
    assert np.ptp(np.abs(d), axis=0).max() > 0.5  # not all segments are parallel


def test_surface_candidates_approach_along_inward_normals(hand):
    m = trimesh.creation.icosphere(4, 0.04)
    m.apply_translation([0.5, 0.0, 0.9])
    sdf = MeshSdf.from_mesh(m)
    rated = plan_surface(m, 20, hand, rng=0, sdf=sdf)
    assert len(rated) == 20
    for r in rated:
        X = r["X_WT"]
        gcp = X[:3, 3] + X[:3, :3] @ hand.X_TG[:3, 3]
        d = np.array([0.5, 0.0, 0.9]) - gcp
        # Aimed along the inward (face) normal of a sphere: the axis passes by the centre.
        assert np.linalg.norm(d - np.dot(d, X[:3, 2]) * X[:3, 2]) < 2e-3
        assert r["planner"] == "surface" and r["num_contacts"] > 0
    # Candidates are at contact: settling them again moves them by less than 2 mm.
    X = np.stack([r["X_WT"] for r in rated])
    pre = np.stack([r["preshape_tendon"] for r in rated])
    _, t, ok = hand.settle(sdf, X, advance=True, preshape=pre)
    assert np.all(ok) and np.max(np.abs(t)) < 2e-3


def test_skeleton_candidates_wrap_the_axis_or_approach_its_ends(hand):
    m = lying_cylinder()
    rated = plan_skeleton(m, 40, hand, PlannerParams(end_fraction=0.25), rng=1)
    assert len(rated) == 40
    axis = np.array([1.0, 0, 0])
    perp = ends = 0
    for r in rated:
        R = r["X_WT"][:3, :3]
        if abs(R[:, 2] @ axis) < 0.05:  # perpendicular: finger joint axes along the segment
            assert abs(R[:, 1] @ axis) > 0.99
            perp += 1
        else:  # end point: approach along the axis
            assert abs(R[:, 2] @ axis) > 0.98
            ends += 1
    assert perp > 0 and ends > 0
    assert np.mean([r["epsilon"] > 0 for r in rated]) > 0.2


def test_plan_candidates_counts_frames_and_top_filter(hand):
    m = lying_cylinder()
    X_WO = np.eye(4)
    X_WO[:3, 3] = [0.5, 0.0, 0.9]
    params = PlannerParams(num_candidates=30, top_only=True, top_angle=50.0)
    cands = plan_candidates(m, params, hand, rng=2, X_WO=X_WO)
    assert len(cands) == 30
    np.testing.assert_allclose(
        candidate_poses(cands, "O"), pose_inverse(X_WO) @ candidate_poses(cands, "W"), atol=1e-12
    )
    assert all(-c.approach_W[2] >= np.cos(np.radians(50.0)) - 1e-9 for c in cands)
    assert all(c.preshape in params.preshapes for c in cands)
    for c in cands:
        np.testing.assert_allclose(c.preshape_theta, hand.preshape_theta(c.preshape_tendon)[0])


def test_robust_pool_keeps_the_most_robust_on_the_planning_mesh(hand):
    m = lying_cylinder()
    plain = plan_candidates(m, PlannerParams(num_candidates=12), hand, rng=3)
    assert all(np.isnan(c.robustness) for c in plain)
    params = PlannerParams(num_candidates=12, robust_pool=3, robust_samples=4)
    cands = plan_candidates(m, params, hand, rng=3)
    assert len(cands) == 12
    rob = np.array([c.robustness for c in cands])
    assert np.all((rob >= 0) & (rob <= 1))
    # The kept third is at least as robust (on the planning mesh) as a plain draw.
    pfc_plain = q.force_closure_probabilities(
        hand,
        MeshSdf.from_mesh(m),
        candidate_poses(plain),
        4,
        rng=0,
        preshape=np.stack([c.preshape_tendon for c in plain]),
    )
    assert rob.mean() >= pfc_plain.mean()
    with pytest.raises(ValueError, match="robust_pool"):
        plan_candidates(m, PlannerParams(num_candidates=2, robust_pool=0), hand)


def test_robust_pool_ranks_by_the_chosen_label(hand, monkeypatch):
    """The pool keeps the highest P(FC) (robust_label "pfc") or the highest P(FC_env)
    ("pfc_env"), in planned order; labels stubbed so the two rankings disagree."""

    def labels(hand_, sdf, X, *args, **kwargs):
        n = len(X)
        return np.linspace(1.0, 0.0, n), np.linspace(0.0, 1.0, n)  # P(FC) falls, P(FC_env) rises

    monkeypatch.setattr(candidates_module, "force_closure_labels", labels)
    m = lying_cylinder()
    plain = plan_candidates(m, PlannerParams(num_candidates=12), hand, rng=3)
    by_pfc = plan_candidates(m, PlannerParams(num_candidates=4, robust_pool=3), hand, rng=3)
    by_env = plan_candidates(
        m, PlannerParams(num_candidates=4, robust_pool=3, robust_label="pfc_env"), hand, rng=3
    )
    first, last = candidate_poses(plain[:4]), candidate_poses(plain[-4:])
    np.testing.assert_allclose(candidate_poses(by_pfc), first)
    np.testing.assert_allclose(candidate_poses(by_env), last)
    np.testing.assert_allclose([c.robustness for c in by_env], np.linspace(1, 0, 12)[-4:])
    with pytest.raises(ValueError, match="robust_label"):
        plan_candidates(m, PlannerParams(num_candidates=2, robust_label="lift"), hand)


def test_aim_offsets_move_the_aim_point(hand):
    m = lying_cylinder()
    params = PlannerParams(num_candidates=8, aim_offsets=((0.06, 0.0),))
    cands = plan_candidates(m, params, hand, rng=1, planners=("surface",))
    X = candidate_poses(cands)
    z = X[:, :3, 2]
    aim = X[:, :3, 3] + 0.06 * X[:, :3, 0]  # 6 cm along the fingers from the TCP
    gcp = X[:, :3, 3] + np.einsum("nij,j->ni", X[:, :3, :3], hand.X_TG[:3, 3])
    # The approach line through the aim point meets the cylinder; through the GCP mostly not.
    hits = m.ray.intersects_any(aim - 0.3 * z, z)
    assert hits.all()
    assert m.ray.intersects_any(gcp - 0.3 * z, z).mean() < 1.0


def test_bad_inputs_raise(hand):
    with pytest.raises(ValueError, match="mesh"):
        plan_candidates(trimesh.Trimesh(), PlannerParams(num_candidates=1), hand)
    with pytest.raises(ValueError, match="planners"):
        plan_candidates(lying_cylinder(), PlannerParams(num_candidates=1), hand, planners=("x",))
    with pytest.raises(ValueError, match="rng"):
        plan_surface(lying_cylinder(), 1, hand, rng="seed")
    with pytest.raises(ValueError, match="X_WO"):
        plan_candidates(lying_cylinder(), PlannerParams(num_candidates=1), hand, X_WO=np.eye(3))


def test_scene_stand_ins_see_the_front_and_touch_the_back():
    m = trimesh.creation.box((0.06, 0.06, 0.1))
    m.apply_translation([0.55, -0.25, 0.9])
    cam = np.array([0.0, -0.1, 1.5])
    p, n = visible_points(m, cam, 100, rng=0)
    assert 50 <= len(p) <= 100
    assert np.all(np.sum((p - cam) * n, axis=1) < 0)  # all face the camera
    assert not np.any(n[:, 0] > 0.9)  # the face opposite the camera (+x) is hidden
    cp, cn = back_touch(m, cam, p, rng=0)
    assert cn[0, 0] > 0.9 or cn[0, 1] > 0.9  # a face turned away from the camera
    with pytest.raises(ValueError, match="camera"):
        visible_points(m, [np.nan, 0, 0])
    s = make_scene("cylinder", 0.3, rng=1, radius=0.03, length=0.1)
    assert len(s.visual_points) == 100 and len(s.contact_points) == 1
    assert np.all(s.visual_points[:, 2] > 0.85)
