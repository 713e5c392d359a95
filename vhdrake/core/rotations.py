"""Rotation helpers on rotation matrices and rotation vectors, via scipy's ``Rotation``.

A rotation matrix ``R_AB`` (3, 3) takes vectors expressed in frame B to frame A; a rotation
vector ``w`` (3,) is axis × angle (rad), the axis expressed in the frame the rotation acts in.
Functions taking ``w`` or ``R`` also accept stacks, (N, 3) or (N, 3, 3).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation, Slerp


def rotation_from_vector(w) -> np.ndarray:
    """Rotation matrix (3, 3) of rotation vector ``w`` (3,) (axis × angle, rad); (N, 3, 3)
    for (N, 3)."""
    return Rotation.from_rotvec(np.asarray(w, dtype=np.float64)).as_matrix()


def rotations_about_axis(axis, theta) -> np.ndarray:
    """Rotation matrices (..., 3, 3) about one unit ``axis`` (3,) by angles ``theta`` (..., rad)."""
    theta = np.asarray(theta, dtype=np.float64)
    w = theta.reshape(-1, 1) * np.asarray(axis, dtype=np.float64).reshape(1, 3)
    return Rotation.from_rotvec(w).as_matrix().reshape(theta.shape + (3, 3))


def rotation_vector(R) -> np.ndarray:
    """Inverse of :func:`rotation_from_vector`: axis × angle (rad, angle in [0, π]) of rotation
    matrix ``R`` (3, 3) → (3,); (N, 3) for (N, 3, 3)."""
    return Rotation.from_matrix(np.asarray(R, dtype=np.float64)).as_rotvec()


def rotation_angle(R_a, R_b) -> float:
    """Angle (rad, in [0, π]) of the relative rotation ``R_aᵀ R_b`` between two rotation
    matrices (3, 3)."""
    relative = Rotation.from_matrix(np.asarray(R_a, dtype=np.float64)).inv() * Rotation.from_matrix(
        np.asarray(R_b, dtype=np.float64)
    )
    return float(relative.magnitude())


def slerp(R0, R1) -> Slerp:
    """Geodesic interpolation from ``R0`` (τ = 0) to ``R1`` (τ = 1), both (3, 3):
    ``slerp(R0, R1)(τ).as_matrix()`` is ``R0 · exp(τ · log(R0ᵀ R1))``."""
    ends = np.stack([np.asarray(R0, dtype=np.float64), np.asarray(R1, dtype=np.float64)])
    return Slerp([0.0, 1.0], Rotation.from_matrix(ends))


def align_z(R0, direction) -> np.ndarray:
    """``R0`` (3, 3) turned by the smallest rotation that takes its z axis onto ``direction``
    (3,; normalised here). Opposite directions turn half way round ``R0``'s x axis.
    (getRotation of the thesis's Algorithm 2.)"""
    R0 = np.asarray(R0, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64).reshape(-1)
    length = float(np.linalg.norm(d)) if d.shape == (3,) else 0.0
    if not (np.isfinite(length) and length >= 1e-12):
        raise ValueError(f"direction: expected a finite non-zero 3-vector, got {direction!r}")
    d = d / length
    z = R0[:, 2]
    axis = np.cross(z, d)
    s, c = np.linalg.norm(axis), float(np.clip(np.dot(z, d), -1.0, 1.0))
    if s < 1e-12:
        if c > 0:
            return R0.copy()
        return rotation_from_vector(math.pi * R0[:, 0]) @ R0
    return rotation_from_vector(axis / s * math.atan2(s, c)) @ R0
