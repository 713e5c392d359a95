"""Termination of the exploration (thesis §3.6.1): the explored fraction (eqs 3.48–3.49,
harness only — it needs the ground truth) and the two stop rules. Positions in W, m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vhdrake.exploration._checks import points


def explored_fraction(surface_points, contacts_p, r_E: float = 0.02) -> float:
    """E_n / |M| (eqs 3.48–3.49): fraction of (area-uniform) ground-truth surface samples
    within ``r_E`` m of any contact. Harness-side: it needs the ground truth."""
    M = points("surface_points", surface_points)
    if len(contacts_p) == 0:
        return 0.0
    return float(np.mean(explored_mask(M, contacts_p, r_E)))


def explored_mask(surface_points, contacts_p, r_E: float = 0.02) -> np.ndarray:
    """Boolean (M,) mask e_n(m) of eq 3.48."""
    from scipy.spatial import cKDTree

    C = points("contacts_p", contacts_p)
    d, _ = cKDTree(C).query(np.asarray(surface_points, dtype=np.float64), k=1)
    return d < r_E


@dataclass
class TerminationMonitor:
    """The two stop rules of §3.6.1, fed with the explored fraction after each contact.

    ``update(fraction)`` returns ``"explored"`` when ``fraction ≥ target`` (80 %),
    ``"stuck"`` after ``patience`` (10) successive contacts that each raised it by less than
    ``min_gain`` (no new information), else ``None``."""

    target: float = 0.8
    patience: int = 10
    min_gain: float = 1e-9
    best: float = 0.0
    stale: int = 0

    def update(self, fraction: float) -> str | None:
        if not np.isfinite(fraction):
            raise ValueError(f"fraction: expected a finite explored fraction, got {fraction!r}")
        if fraction >= self.target:
            return "explored"
        if fraction > self.best + self.min_gain:
            self.best, self.stale = fraction, 0
        else:
            self.stale += 1
        return "stuck" if self.stale >= self.patience else None
