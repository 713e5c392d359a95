"""Tests of the ARMAR-6 tendon model (thesis §4.5.4, eqs 4.9–4.19, Table 4.4)."""

import dataclasses
import math

import numpy as np
import pytest

from vhdrake.control import tendon
from vhdrake.robot import armar6 as A

FINGER = tendon.finger_params()
THUMB = tendon.thumb_params()
COMMANDS = np.linspace(0.0, 1.0, 41)


def _check_equilibrium(state, p, tol=1e-9):
    """Free joints balance; joints on the open stop are pushed open, joints on a bound closed."""
    tau = tendon.joint_torques(state.tension, state.theta, p)
    scale = max(p.spring_stiffness) * math.pi
    for i, th in enumerate(state.theta):
        if th <= 1e-12:
            assert tau[i] <= tol * scale
        elif th >= state.upper_bounds[i] - 1e-12:
            assert tau[i] >= -tol * scale
        else:
            assert abs(tau[i]) <= tol * scale


def test_table_4_4_lever_arms():
    r_open = tendon.lever_arms(np.zeros(3), FINGER)
    r_closed = tendon.lever_arms(np.full(3, math.pi / 2), FINGER)
    np.testing.assert_allclose(r_open, 7.5e-3, rtol=1e-12)
    np.testing.assert_allclose(r_closed, 10.6e-3, atol=0.05e-3)  # Table 4.4, "R_i(90°)"
    assert np.all(
        np.diff(tendon.lever_arms(np.linspace(0, 1.5, 7)[:, None] * [1, 1, 1], FINGER)[:, 0]) > 0
    )


def test_segment_lengths_are_the_armar6_models():
    # Table 4.4 lists the middle finger's segments: 60, 39, 30 mm.
    assert tendon.finger_params("middle").segment_lengths == (0.060, 0.039, 0.030)
    for name, lengths in A.FINGER_SEGMENTS.items():
        assert tendon.finger_params(name.lower()).segment_lengths == lengths
    assert THUMB.segment_lengths == A.THUMB_SEGMENTS == (0.044, 0.045)


@pytest.mark.parametrize("p", [FINGER, THUMB], ids=["finger", "thumb"])
def test_closing_is_monotonic_and_reaches_the_command(p):
    thetas = np.array([tendon.quasi_static_closing(s, p) for s in COMMANDS])
    assert np.all(np.diff(thetas, axis=0) >= -1e-12)  # every joint closes monotonically
    assert np.all(np.diff(thetas.sum(axis=1)) > 0)  # and the chain as a whole strictly
    np.testing.assert_allclose(tendon.closure_fraction(thetas, p), COMMANDS, atol=1e-9)
    assert np.all(thetas >= 0.0) and np.all(thetas <= math.pi / 2 + 1e-12)


@pytest.mark.parametrize("p", [FINGER, THUMB], ids=["finger", "thumb"])
def test_open_and_closed_ends(p):
    np.testing.assert_array_equal(tendon.quasi_static_closing(0.0, p), 0.0)
    closed = tendon.quasi_static_closing(1.0, p)
    np.testing.assert_allclose(closed, math.pi / 2, atol=1e-9)
    assert tendon.solve_quasi_static(0.0, p).tension == 0.0
    assert tendon.solve_quasi_static(1.0, p).saturated


@pytest.mark.parametrize("p", [FINGER, THUMB], ids=["finger", "thumb"])
def test_torque_balance_at_the_solution(p):
    for s in COMMANDS:
        state = tendon.solve_quasi_static(s, p)
        _check_equilibrium(state, p)
        if 0.0 < s < 1.0:
            assert state.tension > 0.0 and not state.force_limited


def test_torque_balance_with_random_obstacles():
    rng = np.random.default_rng(7)
    for _ in range(40):
        joint = int(rng.integers(0, 3))
        angle = float(rng.uniform(0.0, math.pi / 2))
        s = float(rng.uniform(0.0, 1.0))
        state = tendon.solve_quasi_static(s, FINGER, blocked={joint: angle})
        assert state.theta[joint] <= angle + 1e-12
        _check_equilibrium(state, FINGER)
        reach = float(tendon.tendon_length(state.upper_bounds, FINGER)) / FINGER.total_travel
        assert state.shortening == pytest.approx(min(s, reach), abs=1e-9)


def test_blocked_proximal_joint_lets_medial_and_distal_close_further():
    s = 0.5
    free = tendon.quasi_static_closing(s, FINGER)
    block = 0.5 * free[0]
    wrapped = tendon.quasi_static_closing(s, FINGER, blocked={0: block})
    assert wrapped[0] == pytest.approx(block, abs=1e-12)
    assert wrapped[1] > free[1] + math.radians(5)
    assert wrapped[2] > free[2] + math.radians(5)
    # Same tendon shortening, taken up by the free joints.
    assert tendon.closure_fraction(wrapped, FINGER) == pytest.approx(s, abs=1e-9)
    # Pulling on: the free joints reach their limits while the proximal stays on the obstacle.
    final = tendon.quasi_static_closing(1.0, FINGER, blocked={0: block})
    np.testing.assert_allclose(final, [block, math.pi / 2, math.pi / 2], atol=1e-9)


def test_joints_leave_the_open_stop_in_order_of_pretension_tension():
    # Pretension tensions K θ0 / R0: proximal 0.67·30 < medial 0.82·30 < distal 0.82·35.
    first = tendon.quasi_static_closing(0.03, FINGER)
    assert first[0] > 0.0 and first[2] == 0.0


def test_thumb_needs_less_motor_force_and_is_ahead_under_equal_force_limits():
    """§4.5.4: the finger motor pulls 12 joints, the thumb motor 2, so the thumb closes faster.

    Under a pure position command both chains reach the same closure fraction (the tendon
    length model is linear); the difference is the motor load, n_chains × tension.
    """
    for s in COMMANDS[1:]:
        fs = tendon.solve_quasi_static(s, FINGER)
        ts = tendon.solve_quasi_static(s, THUMB)
        assert fs.shortening == pytest.approx(ts.shortening, abs=1e-9)
        assert fs.motor_force > 3.0 * ts.motor_force
    limit = 20.0  # N, the same for both motors
    for s in (0.5, 0.75, 1.0):
        finger = tendon.solve_quasi_static(s, FINGER, max_motor_force=limit)
        thumb = tendon.solve_quasi_static(s, THUMB, max_motor_force=limit)
        assert finger.force_limited and not thumb.force_limited
        assert thumb.shortening > finger.shortening + 0.1
        _check_equilibrium(finger, FINGER)


def test_angles_depend_only_on_spring_ratios():
    stiff = dataclasses.replace(
        FINGER, spring_stiffness=tuple(3 * k for k in FINGER.spring_stiffness)
    )
    for s in (0.2, 0.6):
        a = tendon.solve_quasi_static(s, FINGER)
        b = tendon.solve_quasi_static(s, stiff)
        np.testing.assert_allclose(a.theta, b.theta, atol=1e-9)
        assert b.tension == pytest.approx(3 * a.tension, rel=1e-9)


def test_joint_torque_sign_convention_and_vectorisation():
    theta = np.zeros((4, 3))
    tau_slack = tendon.joint_torques(0.0, theta, FINGER)
    assert tau_slack.shape == (4, 3) and np.all(tau_slack < 0)  # springs open the joints
    tau_pull = tendon.joint_torques(np.full(4, 50.0), theta, FINGER)
    assert np.all(tau_pull > 0)  # a strong pull closes them
    np.testing.assert_allclose(
        tau_pull - tau_slack, 50.0 * tendon.lever_arms(theta, FINGER), rtol=1e-12
    )
    assert tendon.tendon_length(np.full((2, 3), math.pi / 2), FINGER) == pytest.approx(45e-3)


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(ValueError, match="shortening"):
        tendon.quasi_static_closing(1.5, FINGER)
    with pytest.raises(ValueError, match="shortening"):
        tendon.quasi_static_closing(float("nan"), FINGER)
    with pytest.raises(ValueError, match="theta"):
        tendon.lever_arms([0.1, 0.2], FINGER)
    with pytest.raises(ValueError, match="theta"):
        tendon.spring_torques([0.1, np.nan, 0.2], FINGER)
    with pytest.raises(ValueError, match="tension"):
        tendon.joint_torques(-1.0, np.zeros(3), FINGER)
    with pytest.raises(ValueError, match="blocked"):
        tendon.quasi_static_closing(0.5, THUMB, blocked={2: 0.1})
    with pytest.raises(ValueError, match="blocked"):
        tendon.quasi_static_closing(0.5, FINGER, blocked={0: 2.0})
    with pytest.raises(ValueError, match="blocked"):
        tendon.quasi_static_closing(0.5, FINGER, blocked={0: "half"})
    with pytest.raises(ValueError, match="max_motor_force"):
        tendon.quasi_static_closing(0.5, FINGER, max_motor_force=-1.0)
    with pytest.raises(ValueError, match="lever_open"):
        dataclasses.replace(FINGER, lever_open=(7.5e-3, 7.5e-3))
    with pytest.raises(ValueError, match="spring_stiffness"):
        dataclasses.replace(FINGER, spring_stiffness=(0.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="finger"):
        tendon.finger_params("toe")
