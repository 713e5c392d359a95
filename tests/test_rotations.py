"""Rotation helpers (vhdrake.core.rotations): scipy-backed, checked against Rodrigues' formula."""

import math

import numpy as np
import pytest

from vhdrake.core import rotations as rot

UP = np.array([0.0, 0.0, 1.0])


def _rodrigues(w):
    """Reference: R = I + sin θ K + (1 − cos θ) K² for the unit axis's cross matrix K."""
    theta = float(np.linalg.norm(w))
    if theta == 0.0:
        return np.eye(3)
    k = np.asarray(w) / theta
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(theta) * K + (1.0 - math.cos(theta)) * (K @ K)


def test_rotation_helpers_round_trip():
    rng = np.random.default_rng(1)
    for _ in range(20):
        w = rng.normal(size=3)
        w *= rng.uniform(0, np.pi - 1e-3) / np.linalg.norm(w)
        np.testing.assert_allclose(rot.rotation_vector(rot.rotation_from_vector(w)), w, atol=1e-8)
    R = rot.align_z(np.eye(3), -UP)
    np.testing.assert_allclose(R[:, 2], -UP, atol=1e-12)


def test_rotation_from_vector_matches_rodrigues_single_and_batched():
    rng = np.random.default_rng(2)
    W = rng.normal(size=(50, 3))
    batch = rot.rotation_from_vector(W)
    assert batch.shape == (50, 3, 3)
    for w, R in zip(W, batch, strict=True):
        np.testing.assert_allclose(R, _rodrigues(w), atol=1e-14)
        np.testing.assert_allclose(rot.rotation_from_vector(w), R, atol=0)
    np.testing.assert_allclose(rot.rotation_from_vector(np.zeros(3)), np.eye(3), atol=0)


def test_rotation_vector_is_accurate_near_pi_and_zero():
    rng = np.random.default_rng(3)
    for gap in (1e-2, 1e-5, 1e-8):
        u = rng.normal(size=3)
        w = u / np.linalg.norm(u) * (math.pi - gap)
        np.testing.assert_allclose(rot.rotation_vector(_rodrigues(w)), w, atol=1e-12)
    w = np.array([1e-9, -2e-9, 3e-9])
    np.testing.assert_allclose(rot.rotation_vector(_rodrigues(w)), w, atol=1e-20)


def test_rotation_angle():
    rng = np.random.default_rng(4)
    R_a = _rodrigues(rng.normal(size=3))
    for angle in (0.0, 1e-9, 0.3, 2.0, math.pi):
        u = rng.normal(size=3)
        R_b = R_a @ _rodrigues(u / np.linalg.norm(u) * angle)
        assert rot.rotation_angle(R_a, R_b) == pytest.approx(angle, abs=1e-12)
        assert rot.rotation_angle(R_b, R_a) == pytest.approx(angle, abs=1e-12)


def test_slerp_is_the_geodesic():
    rng = np.random.default_rng(5)
    R0, R1 = _rodrigues(rng.normal(size=3)), _rodrigues(rng.normal(size=3))
    path = rot.slerp(R0, R1)
    w = rot.rotation_vector(R0.T @ R1)
    for tau in (0.0, 0.25, 0.5, 1.0):
        np.testing.assert_allclose(path(tau).as_matrix(), R0 @ _rodrigues(tau * w), atol=1e-12)


def test_align_z_is_the_smallest_rotation():
    rng = np.random.default_rng(6)
    R0 = _rodrigues(rng.normal(size=3))
    for d in (rng.normal(size=3), R0[:, 2], -R0[:, 2]):
        R = rot.align_z(R0, 2.0 * d)  # any length: normalised
        np.testing.assert_allclose(R[:, 2], d / np.linalg.norm(d), atol=1e-12)
        expected = math.acos(np.clip(np.dot(R0[:, 2], d) / np.linalg.norm(d), -1, 1))
        assert rot.rotation_angle(R0, R) == pytest.approx(expected, abs=1e-7)
    np.testing.assert_allclose(rot.align_z(R0, -R0[:, 2])[:, 0], R0[:, 0], atol=1e-12)
    with pytest.raises(ValueError, match="direction"):
        rot.align_z(R0, np.zeros(3))
    with pytest.raises(ValueError, match="direction"):
        rot.align_z(R0, [1.0, np.nan, 0.0])


def test_rotations_about_axis_keep_the_batch_shape_and_match_rodrigues():
    axis = np.array([0.0, 0.6, 0.8])
    theta = np.random.default_rng(3).uniform(-math.pi, math.pi, (4, 5, 3))
    R = rot.rotations_about_axis(axis, theta)
    assert R.shape == (4, 5, 3, 3, 3)
    np.testing.assert_allclose(R[1, 2, 0], _rodrigues(theta[1, 2, 0] * axis), atol=1e-14)
    np.testing.assert_allclose(R @ axis, np.broadcast_to(axis, theta.shape + (3,)), atol=1e-14)
