"""Colours of the exploration and GPIS drawings (thesis Table 3.4) and colour maps."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Rgba

# Table 3.4 colour code.
CONTACT_BLUE = Rgba(0.1, 0.3, 0.95, 1.0)
ESTIMATE_GREY = Rgba(0.6, 0.6, 0.6, 0.85)
OBJECT_YELLOW = Rgba(0.95, 0.8, 0.1, 0.35)


def variance_colors(variance: np.ndarray, vmax: float | None = None) -> np.ndarray:
    """Map variances to RGB (N, 3): green (certain) → red (uncertain)."""
    v = np.asarray(variance, dtype=np.float64)
    top = vmax if vmax is not None else max(float(np.max(v)) if v.size else 1.0, 1e-12)
    t = np.clip(v / top, 0.0, 1.0)[:, None]
    return (1.0 - t) * np.array([0.1, 0.8, 0.2]) + t * np.array([0.9, 0.1, 0.1])


def rating_colors(ratings: np.ndarray) -> np.ndarray:
    """Map ratings to RGB (N, 3), Table 3.4: red (low) → green (high), scaled to their range."""
    r = np.asarray(ratings, dtype=np.float64).reshape(-1)
    if r.size == 0:
        return np.empty((0, 3))
    lo, hi = float(np.min(r)), float(np.max(r))
    t = (r - lo) / (hi - lo) if hi > lo else np.ones_like(r)
    return (1.0 - t)[:, None] * np.array([0.9, 0.1, 0.1]) + t[:, None] * np.array([0.1, 0.8, 0.2])
