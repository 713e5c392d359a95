"""Homogeneous transforms as (..., 4, 4) arrays: ``X_AB`` takes points in frame B to frame A."""

from __future__ import annotations

import numpy as np


def homogeneous(R=None, p=None) -> np.ndarray:
    """The 4×4 transform with rotation ``R`` (3, 3; identity if None) and translation ``p``
    (3,, m; zero if None)."""
    X = np.eye(4)
    if R is not None:
        X[:3, :3] = R
    if p is not None:
        X[:3, 3] = p
    return X


def pose_inverse(X) -> np.ndarray:
    """Inverse of homogeneous transforms (..., 4, 4): ``X_BA`` from ``X_AB``."""
    X = np.asarray(X, dtype=float)
    R = X[..., :3, :3]
    out = np.zeros_like(X)
    Rt = np.swapaxes(R, -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, X[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out
