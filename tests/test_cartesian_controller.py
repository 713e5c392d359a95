"""Cartesian/null-space arm control (eqs 4.2–4.7): pure functions and the LeafSystem."""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import MultibodyPlant

from vhdrake.control.cartesian import (
    CartesianGains,
    bounded_twist,
    damped_pseudo_inverse,
    feedforward_twist,
    joint_limit_avoidance_velocity,
    joint_velocity_command,
    normalized_limit_distance,
    nullspace_basis,
    nullspace_velocity,
    pose_error,
)
from vhdrake.robot import armar6 as A
from vhdrake.systems.controllers.cartesian_nullspace_controller import (
    ArmKinematics,
    CartesianNullspaceController,
)


@pytest.fixture(scope="module")
def arm():
    plant = MultibodyPlant(0.0)
    A.add_armar6(plant)
    plant.Finalize()
    kin = ArmKinematics(plant, A.arm_joint_names("right"), plant.GetFrameByName("right_tcp"))
    q0 = plant.GetPositions(plant.CreateDefaultContext())
    return plant, kin, q0


def track(kin, q_full, target_fn, T, dt, gains):
    """Kinematic closed loop (ideal joint velocity tracking). Returns final q, final error
    (m, deg), minimum over time of the min normalised joint-limit distance, and the path."""
    q = q_full.copy()
    dmin = np.inf
    path = []
    for k in range(int(round(T / dt))):
        kin.set_positions(q)
        X = kin.pose()
        path.append(X.translation())
        V = bounded_twist(X, target_fn(k * dt), gains)
        qa = q[kin.q_indices]
        qd = joint_velocity_command(
            kin.jacobian(), V, qa, kin.lower, kin.upper, kin.velocity_limit, gains
        )
        q[kin.q_indices] = np.clip(qa + dt * qd, kin.lower, kin.upper)
        dmin = min(dmin, normalized_limit_distance(q[kin.q_indices], kin.lower, kin.upper).min())
    kin.set_positions(q)
    e = pose_error(kin.pose(), target_fn(T))
    return q, np.linalg.norm(e[3:]), np.degrees(np.linalg.norm(e[:3])), dmin, np.array(path)


def test_pose_error_and_bounded_twist():
    X_WE = RigidTransform(RollPitchYaw(0, 0, 0), [0, 0, 0])
    X_WD = RigidTransform(RollPitchYaw(0, 0, 0.2), [1.0, 0, 0])
    e = pose_error(X_WE, X_WD)
    assert e == pytest.approx([0, 0, 0.2, 1.0, 0, 0])
    g = CartesianGains(kp_position=3.0, max_linear_speed=0.25, kp_rotation=3.0)
    V = bounded_twist(X_WE, X_WD, g)
    assert V[3:] == pytest.approx([0.25, 0, 0])  # clipped
    assert V[:3] == pytest.approx([0, 0, 0.6])  # 3 × 0.2, under the 1 rad/s bound
    with pytest.raises(ValueError, match="kp_position"):
        CartesianGains(kp_position=0.0)


def test_feedforward_twist_is_the_targets_motion_and_ignores_jumps():
    g = CartesianGains()
    X0 = RigidTransform(RollPitchYaw(0, 0, 0), [0.5, 0.0, 1.0])
    X1 = RigidTransform(RollPitchYaw(0, 0, 0.002), [0.5, 0.0, 1.0 - 0.0004])
    assert feedforward_twist(X0, X1, 0.01, g) == pytest.approx([0, 0, 0.2, 0, 0, -0.04])
    jump = RigidTransform(RollPitchYaw(0, 0, 0), [0.5, 0.0, 0.9])  # 10 m/s: a new target
    assert np.all(feedforward_twist(X0, jump, 0.01, g) == 0.0)
    V = bounded_twist(X1, X1, g, feedforward_twist(X0, X1, 0.01, g))  # on target: follow it
    assert V == pytest.approx([0, 0, 0.2, 0, 0, -0.04])
    with pytest.raises(ValueError, match="dt"):
        feedforward_twist(X0, X1, 0.0, g)


def test_limit_avoidance_eq_4_5():
    lo, hi = np.array([-1.0, 0.0, -np.inf]), np.array([1.0, 2.0, np.inf])
    qa = joint_limit_avoidance_velocity(np.array([-1.0, 2.0, 5.0]), lo, hi)
    assert qa == pytest.approx([1.0, -1.0, 0.0])  # away from the limits; 0 if continuous
    assert joint_limit_avoidance_velocity(np.array([0.0, 1.0, 0.0]), lo, hi) == pytest.approx(
        [0, 0, 0], abs=1e-12
    )
    d = normalized_limit_distance(np.array([0.5, 0.5, 0.0]), lo, hi)
    assert d[:2] == pytest.approx([0.25, 0.25]) and np.isinf(d[2])
    with pytest.raises(ValueError, match="shape"):
        joint_limit_avoidance_velocity(np.zeros(2), lo, hi)


def test_nullspace_motion_leaves_end_effector_still(arm):
    plant, kin, q0 = arm
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = q0.copy()
        q[kin.q_indices] += rng.uniform(-0.5, 0.5, 8)
        kin.set_positions(q)
        J = kin.jacobian()
        assert nullspace_basis(J).shape == (8, 2)  # 8 DOF - 6 = 2
        qa = rng.normal(size=8)
        qn = nullspace_velocity(J, qa)
        assert np.linalg.norm(qn) > 1e-3
        assert np.linalg.norm(J @ qn) < 1e-10 * max(1.0, np.linalg.norm(qn))
        # Projection: N Nᵀ is idempotent and qa − qn is orthogonal to the kernel.
        assert nullspace_velocity(J, qn) == pytest.approx(qn, abs=1e-12)
    # Damped pseudo-inverse approaches the pseudo-inverse.
    assert damped_pseudo_inverse(J, 1e-6) == pytest.approx(np.linalg.pinv(J), abs=1e-6)


def test_twenty_random_reachable_poses_converge(arm):
    plant, kin, q0 = arm
    rng = np.random.default_rng(42)
    gains = CartesianGains()
    margin = 0.1
    lo = np.where(np.isfinite(kin.lower), kin.lower + margin, -np.inf)
    hi = np.where(np.isfinite(kin.upper), kin.upper - margin, np.inf)
    errors = []
    for _ in range(20):
        q_goal = q0.copy()
        q_goal[kin.q_indices] = np.clip(q0[kin.q_indices] + rng.uniform(-0.4, 0.4, 8), lo, hi)
        kin.set_positions(q_goal)
        X_goal = kin.pose()
        _, ep, er, _, _ = track(kin, q0, lambda t, X=X_goal: X, 6.0, 0.01, gains)
        errors.append((ep, er))
    errors = np.array(errors)
    assert np.all(errors[:, 0] < 2e-3), errors
    assert np.all(errors[:, 1] < 1.0), errors


def test_nullspace_term_keeps_joints_away_from_limits_on_long_path(arm):
    plant, kin, q0 = arm
    kin.set_positions(q0)
    X0 = kin.pose()

    def target(t):  # 0.6 m sweep to the left and forward, then back; orientation fixed
        s = np.sin(np.pi * min(t / 8.0, 1.0))
        return RigidTransform(X0.rotation(), X0.translation() + s * np.array([0.25, 0.55, -0.1]))

    results = {}
    for p_N in (0.0, 1.5):
        _, ep, er, dmin, path = track(kin, q0, target, 10.0, 0.01, CartesianGains(p_N=p_N))
        assert ep < 2e-3 and er < 1.0
        results[p_N] = (dmin, path)
    d_without, d_with = results[0.0][0], results[1.5][0]
    assert d_with > d_without + 0.015, (d_without, d_with)
    # The end effector path is (nearly) the same: the null-space term does not move E.
    dev = np.max(np.linalg.norm(results[0.0][1] - results[1.5][1], axis=1))
    assert dev < 5e-3, dev


def test_joint_velocity_respects_limits_and_validates():
    J = np.hstack([np.eye(6), np.zeros((6, 2))])
    qd = joint_velocity_command(
        J, np.full(6, 10.0), np.zeros(8), -np.ones(8), np.ones(8), 1.71, CartesianGains(p_N=0)
    )
    assert np.max(np.abs(qd)) == pytest.approx(1.71)
    assert qd[:6] == pytest.approx(np.full(6, 1.71), rel=1e-3)  # direction kept
    with pytest.raises(ValueError, match="6"):
        joint_velocity_command(J[:5], np.zeros(6), np.zeros(8), -np.ones(8), np.ones(8), 1.0)


def test_a_joint_at_its_limit_hands_the_motion_to_the_others():
    rng = np.random.default_rng(3)
    J = rng.normal(size=(6, 8))
    V = rng.normal(size=6) * 0.1
    lower, upper = -np.ones(8), np.ones(8)
    task = CartesianGains(p_N=0.0, damping=1e-4)
    free = joint_velocity_command(J, V, np.zeros(8), lower, upper, 10.0, task)
    k = int(np.argmax(np.abs(free)))  # put the joint that moves most at the limit it moves to
    q = np.zeros(8)
    q[k] = lower[k] if free[k] < 0 else upper[k]
    qd = joint_velocity_command(J, V, q, lower, upper, 10.0, task)
    assert qd[k] == pytest.approx(0.0, abs=1e-12)  # it no longer pushes into its limit
    stall = CartesianGains(p_N=0.0, damping=1e-4, limit_margin=None)  # the old rule
    assert np.sign(joint_velocity_command(J, V, q, lower, upper, 10.0, stall)[k]) == np.sign(
        free[k]
    )
    np.testing.assert_allclose(J @ qd, V, atol=1e-4)  # the other 7 joints still do the task
    # Moving away from the limit is allowed: the reversed twist keeps the joint active.
    back = joint_velocity_command(J, -V, q, lower, upper, 10.0, task)
    assert abs(back[k]) > 1e-3 and np.sign(back[k]) == -np.sign(free[k])
    # With the null-space term the joint is pulled off its limit, never into it.
    both = joint_velocity_command(J, V, q, lower, upper, 10.0, CartesianGains(damping=1e-4))
    assert np.sign(both[k]) == -np.sign(free[k])


def test_leaf_system_unit(arm):
    plant, kin, q0 = arm
    dut = CartesianNullspaceController(
        plant, A.arm_joint_names("right"), plant.GetFrameByName("right_tcp"), period=0.01
    )
    ctx = dut.CreateDefaultContext()
    x_plant = np.concatenate([q0, np.zeros(plant.num_velocities())])
    dut.plant_state_input_port().FixValue(ctx, x_plant)
    kin.set_positions(q0)
    X0 = kin.pose()
    X_goal = RigidTransform(X0.rotation(), X0.translation() + [0.0, 0.0, 0.05])
    dut.X_WG_desired_input_port().FixValue(ctx, AbstractValue.Make(X_goal))
    # Before any update: the default command is the plant's default arm posture.
    xd = dut.desired_state_output_port().Eval(ctx)
    assert xd[:8] == pytest.approx(q0[kin.q_indices])
    assert xd[8:] == pytest.approx(np.zeros(8))
    # One discrete update moves the command so that J·Δq points up (+z).
    upd = dut.EvalUniquePeriodicDiscreteUpdate(ctx)
    ctx.get_mutable_discrete_state().SetFrom(upd)
    xd = dut.desired_state_output_port().Eval(ctx)
    dq = xd[:8] - q0[kin.q_indices]
    dp = kin.jacobian()[3:] @ dq
    assert dp[2] > 0 and abs(dp[2]) > 5 * np.linalg.norm(dp[:2])
    V = dut.twist_command_output_port().Eval(ctx)
    assert V[5] == pytest.approx(0.15)  # kp 3/s × 0.05 m
    with pytest.raises(ValueError, match="q must have shape"):
        dut.set_initial_command(ctx, np.zeros(3))


@pytest.mark.parametrize("feedforward", [True, False])
def test_leaf_system_follows_a_moving_target_without_lag(arm, feedforward):
    """A target descending at 4 cm/s (the grasp trajectory's advance) with ideal joint
    tracking: with feed-forward the TCP stays on it; without, v / kp = 13 mm behind."""
    plant, kin, q0 = arm
    gains = CartesianGains(feedforward=feedforward)
    dut = CartesianNullspaceController(
        plant, A.arm_joint_names("right"), plant.GetFrameByName("right_tcp"), gains, period=0.01
    )
    ctx = dut.CreateDefaultContext()
    kin.set_positions(q0)
    X0 = kin.pose()
    q = q0.copy()
    lag = []
    for k in range(150):
        X_D = RigidTransform(X0.rotation(), X0.translation() - [0.0, 0.0, 0.04 * k * 0.01])
        dut.X_WG_desired_input_port().FixValue(ctx, AbstractValue.Make(X_D))
        dut.plant_state_input_port().FixValue(
            ctx, np.concatenate([q, np.zeros(plant.num_velocities())])
        )
        ctx.get_mutable_discrete_state().SetFrom(dut.EvalUniquePeriodicDiscreteUpdate(ctx))
        q[kin.q_indices] = dut.desired_state_output_port().Eval(ctx)[:8]
        kin.set_positions(q)
        lag.append(kin.pose().translation()[2] - X_D.translation()[2])
    steady = np.array(lag[100:])
    if feedforward:
        assert np.abs(steady).max() < 5e-4
    else:
        assert steady == pytest.approx(0.04 / gains.kp_position, abs=1.5e-3)  # discrete: ≈


def test_torso_can_join_the_chain(arm):
    plant, _, q0 = arm
    names = [A.TORSO_JOINT] + A.arm_joint_names("right")
    kin = ArmKinematics(plant, names, plant.GetFrameByName("right_tcp"))
    kin.set_positions(q0)
    assert nullspace_basis(kin.jacobian()).shape == (9, 3)
    X0 = kin.pose()
    goal = RigidTransform(X0.rotation(), X0.translation() + [0.1, 0.15, -0.1])
    q, ep, er, _, _ = track(kin, q0, lambda t: goal, 4.0, 0.01, CartesianGains())
    assert ep < 2e-3 and er < 1.0
    torso = plant.GetJointByName(A.TORSO_JOINT).position_start()
    assert abs(q[torso] - q0[torso]) > 1e-3  # the torso took part
