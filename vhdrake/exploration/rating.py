"""Rating candidate touch targets (RATEANDSELECTTARGET, thesis §3.3): IGEF (Ψ1–Ψ4, eqs
3.61–3.68, Algorithm 3), GP-V (posterior variance, eq 3.57), RND, and the argmax.

Positions in W, m; normals unit outward; ``R_WF`` the fingertip orientation.

Tuning parameters the thesis leaves open (Table 3.1), chosen here (see :class:`IgefParams`):
σ1 = 4.5 cm, μ3 = 4 cm, σ3 = 1 cm, σα = 0.7 rad (Ψ4 = e^{−1} at a ~60° turn: rotation
counts but does not forbid going round an edge). They come from a grid of IGEF runs on the
whole exploration set, seeds 0–2 (``apps/tune_exploration.py``; grid: docs/results/exploration.md):
against the first choice σ1 = μ3 = 3 cm (picked on the simulated sphere) they lower the mean
final surface RMSE from 4.2 to 3.6 mm at about 10 % more path. With the candidate rule
``CandidateRules.min_psi1`` = 0.36 (:mod:`vhdrake.exploration.candidates`), candidates lie at
least 3 cm from every contact, and Ψ2 prefers the next touch at 4 cm, where the 2 cm discs
that neighbouring contacts explore just meet.

One deviation: Ψ2 aggregates contacts with ``max`` instead of the sum of eq 3.64
(``IgefParams.psi2_aggregate``). With the sum, a candidate over explored surface sits near μ3
of many contacts and outscores the frontier, so the path turns back into explored regions and
stalls ("stuck" at 45–75 % on the sphere); with ``max`` every seed reached 80 %. The benchmark
sweeps σ1, σ3, μ3, σα (``apps/bench_exploration.py --sweep``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vhdrake.exploration._checks import points, unit, vec3
from vhdrake.exploration.trajectory import approach_control_points, bezier_lengths

STRATEGIES = ("rnd", "gpv", "igef")


def check_strategy(strategy: str) -> str:
    """``strategy`` if it is one of :data:`STRATEGIES`, else a ``ValueError`` naming it."""
    if strategy not in STRATEGIES:
        raise ValueError(f"strategy: expected one of {STRATEGIES}, got {strategy!r}")
    return strategy


@dataclass(frozen=True, kw_only=True)
class IgefParams:
    """Tuning of the Information Gain Estimation Function (eqs 3.61–3.68; Table 3.1)."""

    sigma1: float = 0.045  # σ1 of Ψ1, m
    sigma3: float = 0.01  # σ3 of Ψ2, m
    mu3: float = 0.04  # μ3 of Ψ2: preferred distance to previous contacts, m
    sigma_alpha: float = 0.7  # σα of Ψ4, rad
    R0: float = 0.05  # candidate radius around the fingertip (Algorithm 3), m
    # Aggregate of Ψ2 over contacts: "sum" (eq 3.64) or "max". The sum grows with the number
    # of contacts around a candidate, so over explored surface it outweighs Ψ1 and the path
    # turns back into explored regions; "max" keeps Ψ2 in [0, 1] (see the benchmark sweep).
    psi2_aggregate: str = "max"

    def __post_init__(self):
        if self.psi2_aggregate not in ("sum", "max"):
            raise ValueError(
                f"IgefParams.psi2_aggregate: expected 'sum' or 'max', got {self.psi2_aggregate!r}"
            )
        for name in ("sigma1", "sigma3", "mu3", "sigma_alpha", "R0"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"IgefParams.{name}: expected a positive number, got {v!r}")


def igef_terms(
    s_p, s_n, contacts_p, r, v_n, R_WF, params: IgefParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Ψ1..Ψ4 (each (K,)) for candidates ``s_p``/``s_n`` (K, 3) (Algorithm 3).

    Ψ1 = min_c (1 − exp(−‖s−c‖²/σ1²)) (eqs 3.61, 3.63); Ψ2 = Σ_c exp(−(‖s−c‖−μ3)²/σ3²)
    (eqs 3.62, 3.64); Ψ3 = 1/Len(T_r,s) with T of eq 3.83 (eqs 3.65, 3.66, 1/m);
    Ψ4 = exp(−2 sin²(½ arccos(R_z·s_n))/σα²) (eq 3.67; Algorithm 3 prints ``1 − exp``,
    which contradicts the text: Ψ4 must be 1 for zero rotation)."""
    s_p, s_n, C = points("s_p", s_p), points("s_n", s_n), points("contacts_p", contacts_p)
    r, v_n = vec3("r", r), unit("v_n", v_n)
    d = np.linalg.norm(s_p[:, None, :] - C[None, :, :], axis=2)  # (K, N)
    psi1 = np.min(1.0 - np.exp(-(d**2) / params.sigma1**2), axis=1)
    k2 = np.exp(-((d - params.mu3) ** 2) / params.sigma3**2)
    psi2 = np.sum(k2, axis=1) if params.psi2_aggregate == "sum" else np.max(k2, axis=1)
    lengths = bezier_lengths(approach_control_points(r, v_n, s_p, s_n))
    psi3 = 1.0 / np.maximum(lengths, 1e-6)
    cos_a = np.clip(s_n @ np.asarray(R_WF, dtype=np.float64)[:, 2], -1.0, 1.0)
    psi4 = np.exp(-2.0 * np.sin(0.5 * np.arccos(cos_a)) ** 2 / params.sigma_alpha**2)
    return psi1, psi2, psi3, psi4


def igef_rating(s_p, s_n, contacts_p, r, v_n, R_WF, params: IgefParams) -> np.ndarray:
    """Ψ = Ψ1 Ψ2 Ψ3 Ψ4 (eq 3.68) for each candidate, (K,)."""
    psi1, psi2, psi3, psi4 = igef_terms(s_p, s_n, contacts_p, r, v_n, R_WF, params)
    return psi1 * psi2 * psi3 * psi4


def gpv_rating(estimate, s_p) -> np.ndarray:
    """GP-V: posterior variance of the estimate at the candidates (eq 3.57), (K,)."""
    return np.asarray(estimate.variance(points("s_p", s_p)), dtype=np.float64)


def rnd_rating(num: int, rng: np.random.Generator) -> np.ndarray:
    """RND: uniform random ratings, so the argmax is a uniformly random candidate."""
    return rng.random(num)


def select_target(ratings: np.ndarray, rng: np.random.Generator | None = None) -> int:
    """argmax of the ratings; exact ties (e.g. GP-V's saturated prior variance far from all
    contacts) are broken uniformly at random when ``rng`` is given."""
    ratings = np.asarray(ratings, dtype=np.float64)
    if ratings.size == 0:
        raise ValueError("ratings: no candidates to select from")
    if not np.all(np.isfinite(ratings)):
        raise ValueError("ratings: contains NaN or infinite values")
    top = float(ratings.max())
    best = np.flatnonzero(ratings >= top - 1e-12 * max(abs(top), 1.0))
    if rng is None or len(best) == 1:
        return int(best[0])
    return int(best[rng.integers(len(best))])
