"""Tactile sensing models shared by the simulated sensors and the benchmarks (thesis §3.4)."""

from __future__ import annotations

import numpy as np

# The IMU-based fingertip sensor's measured normal error (§3.6.2, Fig 3.39), degrees.
THESIS_NORMAL_ERROR_DEG = 7.3


def perturb_normals(normals, rms_deg: float, rng: np.random.Generator) -> np.ndarray:
    """Tilt unit normals (N, 3) by random angles whose RMS is ``rms_deg`` degrees.

    Each normal is rotated towards a uniformly random tangent direction by the length of an
    isotropic 2-D Gaussian tangent vector (σ = rms/√2 per axis, so the RMS tilt is ``rms_deg``).
    """
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    if not (np.isfinite(rms_deg) and rms_deg >= 0):
        raise ValueError(f"rms_deg: expected a non-negative angle in degrees, got {rms_deg!r}")
    if rms_deg == 0 or len(n) == 0:
        return n.copy()
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    u = np.cross(n, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(n, u)
    t = rng.normal(scale=np.radians(rms_deg) / np.sqrt(2.0), size=(len(n), 2))
    angle = np.linalg.norm(t, axis=1)
    direction = (t[:, :1] * u + t[:, 1:] * v) / np.maximum(angle, 1e-300)[:, None]
    return np.cos(angle)[:, None] * n + np.sin(angle)[:, None] * direction


def perturb_positions(points, rms: float, rng: np.random.Generator) -> np.ndarray:
    """Add isotropic Gaussian noise with 3-D RMS ``rms`` (m) to points (N, 3)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if not (np.isfinite(rms) and rms >= 0):
        raise ValueError(f"rms: expected a non-negative distance in m, got {rms!r}")
    return p + rng.normal(scale=rms / np.sqrt(3.0), size=p.shape)
