"""The right arm's reach model on its own: the exact closest direction within a set of caps,
the reach cone's directions, the pre-touch IK (reaches a reachable pose within its
constraints, rejects an unreachable one), the transit waypoints, and touch planning that
offers plans to the IK in rating order."""

from types import SimpleNamespace

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from vhdrake.control.reach import (
    ReachCone,
    RightArmReach,
    closest_direction_in_cone,
    safe_waypoints,
)
from vhdrake.exploration.reachable_touch import plan_reachable_touch
from vhdrake.exploration.visuo_haptic import TouchPlanParams
from vhdrake.robot import armar6 as A
from vhdrake.robot.fingertips import middle_fingertip
from vhdrake.surface.estimate import GpisParams, estimate_surface

TABLE_Z = 0.85  # m, the default scenario's table top


@pytest.fixture(scope="module")
def reach():
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    A.add_armar6(plant)
    plant.Finalize()
    part = middle_fingertip(plant, scene_graph)
    return RightArmReach(SimpleNamespace(posture="nominal", joint_positions={}), part, TABLE_Z)


def _angle(a, b) -> float:
    return float(np.arccos(np.clip(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b), -1, 1)))


def test_closest_direction_is_a_unit_vector_inside_every_cap():
    rng = np.random.default_rng(1)
    u = rng.normal(size=(200, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    out = rng.normal(size=(200, 3)) * [1.0, 1.0, 0.0]
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    caps = [([0.0, 0.0, -1.0], 0.35), (out, 0.4), ([0.6, 0.8, 0.0], np.cos(np.deg2rad(60)))]
    d = closest_direction_in_cone(u, caps)
    found = np.all(np.isfinite(d), axis=1)
    assert 0.2 < found.mean() < 1.0  # the caps about ``out`` and x may be disjoint
    samples = rng.normal(size=(20000, 3))
    samples /= np.linalg.norm(samples, axis=1, keepdims=True)
    for k in np.flatnonzero(~found):  # NaN only where no direction satisfies every cap
        inside = np.ones(len(samples), dtype=bool)
        for a, c in caps:
            inside &= samples @ np.broadcast_to(np.asarray(a, dtype=float), u.shape)[k] >= c
        assert not inside.any(), k
    np.testing.assert_allclose(np.linalg.norm(d[found], axis=1), 1.0, atol=1e-9)
    for a, c in caps:
        a = np.broadcast_to(np.asarray(a, dtype=float), u.shape)
        assert np.all(np.sum(d[found] * a[found], axis=1) >= c - 1e-9)
    # A direction already inside the caps is its own closest direction; one along a cap's
    # axis (the degenerate case of the boundary construction) too.
    inside = np.array([[0.0, 0.0, -1.0]])
    np.testing.assert_allclose(closest_direction_in_cone(inside, [([0, 0, -1.0], 0.5)]), inside)
    # Outside the one cap: the closest point of its boundary circle, in the plane of u and a.
    d = closest_direction_in_cone([[1.0, 0.0, 0.0]], [([0, 0, -1.0], 0.5)])[0]
    np.testing.assert_allclose(d, [np.sqrt(0.75), 0.0, -0.5], atol=1e-12)


def test_reach_cone_directions():
    cone = ReachCone()
    # About the default scenario's right shoulder and nominal finger direction (unit).
    shoulder, x_nominal = np.array([0.0, -0.35, 1.07]), np.array([0.67, 0.74, 0.03])
    x_nominal /= np.linalg.norm(x_nominal)
    points = np.array([[0.6, -0.2, 0.95]] * 3)
    # Top face and a side face turned to the robot's right: touched down and outward, the
    # latter obliquely. Far face (normal along ô, away from the robot): no direction within
    # the cone's obliquity.
    normals = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.25, 0.0]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    d, ok = cone.directions(points, normals, shoulder, x_nominal)
    assert ok.tolist() == [True, True, False]
    out = (points[0] - shoulder) * [1.0, 1.0, 0.0]
    out /= np.linalg.norm(out)
    for k in (0, 1):
        assert abs(np.linalg.norm(d[k]) - 1.0) < 1e-9
        assert d[k, 2] <= cone.max_up + 1e-9 and d[k] @ out >= cone.min_out - 1e-9
        assert _angle(d[k], x_nominal) <= cone.max_turn + 1e-9
        assert _angle(d[k], -normals[k]) <= cone.max_obliquity
    # The closest such direction to −normal: no sampled direction in the cone is closer.
    samples = np.random.default_rng(0).normal(size=(50000, 3))
    samples /= np.linalg.norm(samples, axis=1, keepdims=True)
    in_cone = (samples[:, 2] <= cone.max_up) & (samples @ out >= cone.min_out)
    in_cone &= samples @ x_nominal >= np.cos(cone.max_turn)
    best = np.max(-normals[:2] @ samples[in_cone].T, axis=1)
    assert np.all(np.sum(d[:2] * -normals[:2], axis=1) >= best - 1e-9)
    assert d[1, 1] > 0  # inward
    np.testing.assert_allclose(d[2], -normals[2])  # infeasible rows keep −normal
    for kwargs, name in (
        ({"max_turn": 0.0}, "max_turn"),
        ({"max_up": 1.0}, "max_up"),
        ({"min_out": -1.5}, "min_out"),
        ({"max_obliquity": 0.0}, "max_obliquity"),
    ):
        with pytest.raises(ValueError, match=name):
            ReachCone(**kwargs)


def test_ik_reaches_a_reachable_pre_touch_pose(reach):
    part = reach.touching_part
    for p_WT, d in (
        ([0.65, -0.15, 0.98], [0.0, 0.0, -1.0]),  # above the default box, fingers down
        ([0.60, -0.30, 0.95], [0.3, 0.5, -0.8]),  # oblique, down and inward
    ):
        d = np.array(d) / np.linalg.norm(d)
        solution = reach.solve(p_WT, d, descent=0.05)
        assert solution is not None, (p_WT, d)
        X_WG, q = solution
        assert X_WG.IsNearlyEqualTo(reach.pose(q), 1e-12)
        assert np.linalg.norm(X_WG.multiply(part.p_GT) - p_WT) <= np.sqrt(3) * 1e-3 + 1e-6
        assert _angle(X_WG.rotation().col(0), d) <= 0.02 + 1e-6  # angle_tol
        assert abs(_angle(X_WG.rotation().col(1), [0, 0, 1]) - np.pi / 2) <= 0.4 + 1e-6
        lower, upper = reach.arm_limits
        assert np.all(q >= lower - 1e-6) and np.all(q <= upper + 1e-6)
    # A seed is accepted and gives a solution too.
    assert reach.solve([0.65, -0.15, 0.98], [0, 0, -1.0], q_seed=q) is not None


def test_ik_rejects_unreachable_poses(reach):
    assert reach.solve([1.6, -0.2, 0.93], [1.0, 0.0, 0.0]) is None  # 1.6 m out
    # Within reach, but an approach lowering the hand by 10 cm would put the pinky (5 cm
    # behind the middle fingertip) within the table margin.
    p_WT, down = [0.65, -0.15, TABLE_Z + 0.05], [0.0, 0.0, -1.0]
    assert reach.solve(p_WT, down) is not None
    assert reach.solve(p_WT, down, descent=0.10) is None


def test_safe_waypoints_pass_above_the_clearance(reach):
    part = reach.touching_part
    q_now = reach.q_nominal
    X_now = reach.pose(q_now)
    X_pre, q_pre = reach.solve([0.60, -0.30, 0.95], [0.3, 0.5, -0.8])
    z_clear = 1.15
    waypoints = safe_waypoints(X_now, q_now, X_pre, q_pre, reach, part, z_clear, steps=6)
    assert len(waypoints) == 7 and waypoints[-1] is X_pre
    np.testing.assert_allclose(waypoints[0].rotation().matrix(), X_now.rotation().matrix())
    np.testing.assert_allclose(waypoints[0].translation()[:2], X_now.translation()[:2])
    for X in waypoints[:-1]:
        assert min(X.translation()[2], X.multiply(part.p_GT)[2]) >= z_clear - 1e-9


def _sphere_estimate():
    rng = np.random.default_rng(0)
    n = rng.normal(size=(300, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    n = n[n[:, 0] < 0.2]  # the half facing the robot
    points = [0.65, -0.15, 0.95] + 0.05 * n
    return estimate_surface(points, n, np.empty((0, 3)), np.empty((0, 3)), GpisParams()), points, n


def test_plans_are_offered_to_the_ik_in_rating_order():
    estimate, points, normals = _sphere_estimate()
    params = TouchPlanParams(max_plans=3)
    calls = []

    def fake_reach(accept_after: int):
        def approach(p, n):
            return -np.asarray(n, dtype=float), np.ones(len(p), dtype=bool)

        def solve(p_WT, direction_W, descent=0.0, normal=None):
            calls.append((np.array(p_WT), np.array(direction_W), descent))
            return ("X_WG", len(calls)) if len(calls) > accept_after else None

        return SimpleNamespace(approach=approach, solve=solve)

    args = (estimate, points, normals, [0.4, -0.3, 1.2], np.eye(3), params)
    plan, solution, rejected = plan_reachable_touch(
        *args, fake_reach(1), rng=np.random.default_rng(0)
    )
    assert plan is not None and solution == ("X_WG", 2) and len(rejected) == 1
    assert not np.allclose(rejected[0], plan.target)
    np.testing.assert_allclose(calls[-1][0], plan.start)
    np.testing.assert_allclose(calls[-1][1], plan.direction)
    assert calls[-1][2] == pytest.approx(params.max_travel * max(0.0, -plan.direction[2]))
    calls.clear()
    plan, solution, rejected = plan_reachable_touch(
        *args, fake_reach(99), rng=np.random.default_rng(0)
    )
    assert plan is None and solution is None and len(rejected) == params.max_plans == len(calls)
