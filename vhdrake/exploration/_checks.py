"""Input checks shared by the exploration modules; errors name the bad argument."""

from __future__ import annotations

import numpy as np


def vec3(name: str, value) -> np.ndarray:
    """``value`` as a finite 3-vector (3,)."""
    v = np.asarray(value, dtype=np.float64).reshape(-1)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: expected 3 finite numbers, got {value!r}")
    return v


def unit(name: str, value) -> np.ndarray:
    """The unit vector (3,) along a non-zero finite ``value``."""
    v = vec3(name, value)
    n = np.linalg.norm(v)
    if n < 1e-12:
        raise ValueError(f"{name}: expected a non-zero direction, got {value!r}")
    return v / n


def points(name: str, value) -> np.ndarray:
    """``value`` as a finite (N, 3) array; a single point (3,) becomes (1, 3)."""
    a = np.asarray(value, dtype=np.float64)
    if a.ndim == 1 and a.shape == (3,):
        a = a[None]
    if a.ndim != 2 or a.shape[1] != 3 or not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected a finite (N, 3) array, got shape {a.shape}")
    return a
