"""Footprint grasps (vhdrake.grasping.footprint): the family's poses, the planner and the
rating that tries them first, and one executed on the station with physics."""

import numpy as np
import pytest
import trimesh

from vhdrake import objects
from vhdrake.control.grasp_trajectory import NAIVE_KEY_POINTS
from vhdrake.grasping.candidates import PlannerParams, plan_candidates
from vhdrake.grasping.footprint import FootprintParams, footprint_poses, mesh_footprint_poses
from vhdrake.grasping.rating import EpsilonRater, FootprintFirst
from vhdrake.grasping.support import SupportPlane
from vhdrake.station.grasp_execution import GraspExecution
from vhdrake.station.scenario import SCENARIO_DIR, load_scenario

TABLE = 0.85


def _box(size, xy=(0.6, -0.2), yaw=0.3):
    """A box resting on the table at ``xy`` (m) turned by ``yaw`` (rad), and dense points."""
    m = trimesh.creation.box(size)
    T = trimesh.transformations.rotation_matrix(yaw, [0, 0, 1])
    T[:3, 3] = [xy[0], xy[1], TABLE + size[2] / 2]
    m.apply_transform(T)
    samples, _ = objects.sample_surface(m, 3000, np.random.default_rng(1))
    return m, np.vstack([m.vertices, samples])


def test_poses_come_down_across_the_minor_axis_below_the_top():
    size = (0.09, 0.18, 0.05)
    _, pts = _box(size, yaw=0.3)
    p = FootprintParams()
    X = footprint_poses(pts, SupportPlane.table(TABLE), p)
    assert X.shape == (len(p.along) * len(p.yaws_deg) * 2, 4, 4)
    minor = np.array([np.cos(0.3), np.sin(0.3), 0.0])  # the box's x axis (0.09 m side)
    for k in (0, 1):  # the centre line, unyawed, both finger directions
        x, z, o = X[k, :3, 0], X[k, :3, 2], X[k, :3, 3]
        np.testing.assert_allclose(z, [0, 0, -1], atol=1e-12)
        assert abs(x @ minor) > 0.999
        assert o[2] == pytest.approx(TABLE + size[2] - p.depth, abs=1e-3)
        # The TCP lies reach beyond the footprint's centre along the fingers.
        np.testing.assert_allclose(o[:2] - p.reach * x[:2], [0.6, -0.2], atol=3e-3)
        np.testing.assert_allclose(X[k, :3, :3].T @ X[k, :3, :3], np.eye(3), atol=1e-12)
        assert np.linalg.det(X[k, :3, :3]) == pytest.approx(1.0)
    assert X[0, :3, 0] @ X[1, :3, 0] == pytest.approx(-1.0)
    # Later grasp lines move along the major axis, by a quarter of the half-extent.
    major = np.array([-np.sin(0.3), np.cos(0.3), 0.0])
    shift = (X[6, :3, 3] - X[6, :3, 0] * p.reach) - (X[0, :3, 3] - X[0, :3, 0] * p.reach)
    assert abs(shift @ major) == pytest.approx(0.25 * 0.09, abs=3e-3)


def test_low_objects_only_and_a_floor_above_the_table():
    _, tall = _box((0.06, 0.06, 0.20))
    assert len(footprint_poses(tall, SupportPlane.table(TABLE))) == 0
    _, flat = _box((0.06, 0.20, 0.015))
    X = footprint_poses(flat, SupportPlane.table(TABLE), FootprintParams(min_height=0.012))
    assert len(X) and np.all(X[:, 2, 3] == pytest.approx(TABLE + 0.012))
    assert len(footprint_poses(flat + [0, 0, -1.0], SupportPlane.table(TABLE))) == 0


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="points"):
        footprint_poses(np.full((10, 3), np.nan), SupportPlane.table(TABLE))
    with pytest.raises(ValueError, match="points"):
        footprint_poses(np.zeros((10, 2)), SupportPlane.table(TABLE))
    with pytest.raises(ValueError, match="strip"):
        FootprintParams(strip=0.0)
    with pytest.raises(ValueError, match="yaws_deg"):
        FootprintParams(yaws_deg=())
    with pytest.raises(ValueError, match="min_points"):
        FootprintParams(min_points=1)
    mesh, _ = _box((0.09, 0.18, 0.05))
    params = PlannerParams(num_candidates=4, footprint=FootprintParams(preshape="fist"))
    with pytest.raises(ValueError, match="footprint.preshape: expected one of"):
        plan_candidates(
            mesh, params, rng=0, planners=("footprint",), support=SupportPlane.table(TABLE)
        )


def test_planner_puts_the_family_first_and_the_rating_tries_it_first():
    mesh, _ = _box((0.09, 0.18, 0.05))
    params = PlannerParams(num_candidates=20)
    cands = plan_candidates(
        mesh,
        params,
        rng=0,
        planners=("surface", "skeleton", "footprint"),
        support=SupportPlane.table(TABLE),
    )
    n_fp = len(params.footprint.along) * len(params.footprint.yaws_deg) * 2
    assert [c.planner for c in cands[:n_fp]] == ["footprint"] * n_fp
    assert {c.planner for c in cands[n_fp:]} <= {"surface", "skeleton"}
    assert len(cands) - n_fp == 20
    assert all(c.preshape == params.footprint.preshape for c in cands[:n_fp])
    X_fp = mesh_footprint_poses(mesh, SupportPlane.table(TABLE))
    np.testing.assert_allclose(np.stack([c.X_WT for c in cands[:n_fp]]), X_fp)
    scores = FootprintFirst(EpsilonRater())(None, cands)
    order = np.argsort(-scores, kind="stable")
    np.testing.assert_array_equal(order[:n_fp], np.arange(n_fp))
    np.testing.assert_array_equal(scores[n_fp:], [c.epsilon for c in cands[n_fp:]])
    with pytest.raises(ValueError, match="support"):
        plan_candidates(mesh, params, rng=0, planners=("footprint",))
    only = plan_candidates(
        mesh, params, rng=0, planners=("footprint",), support=SupportPlane.table(TABLE)
    )
    assert len(only) == n_fp


def test_a_footprint_grasp_lifts_a_low_box():
    """On the station with physics: the first reachable footprint grasp of a 8 x 16 x 4.5 cm
    box of 0.3 kg, closed naively, lifts it."""
    s = load_scenario(SCENARIO_DIR / "grasp.yaml")
    s.object.name, s.object.params, s.object.mass = "box", {"size": [0.08, 0.16, 0.045]}, 0.3
    s.object.xy, s.object.yaw_deg = [0.60, -0.17], 30.0
    ex = GraspExecution(s, key_points=NAIVE_KEY_POINTS)
    plant = ex.station.plant()
    X_WO = plant.EvalBodyPoseInWorld(plant.CreateDefaultContext(), ex.station.info.object_body)
    mesh = ex.station.info.object_model.mesh.copy()
    mesh.apply_transform(X_WO.GetAsMatrix4())
    X = mesh_footprint_poses(mesh, SupportPlane.table(TABLE))
    q = next((q, X_WT) for X_WT in X if (q := ex.arm_positions(X_WT)) is not None)
    r = ex.run(q[1], (0.0, 0.0), q_arm=q[0])
    assert r.lifted and r.failure == "none", r
    assert r.rise_m > 0.08
