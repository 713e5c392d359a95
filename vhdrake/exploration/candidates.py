"""Candidate touch targets on the estimated surface and the selection step
(RATEANDSELECTTARGET of the thesis's Algorithm 2, candidates of Algorithm 3).

:func:`candidate_surface` gives marching-cubes vertices of the GPIS mean (5 mm);
:class:`CandidateRules` with :func:`valid_candidates` / :func:`informative_candidates` filter
them; :func:`choose_touch` rates and selects one (:class:`TouchChoice`). Positions in W, m;
normals unit outward.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vhdrake.exploration._checks import points, vec3
from vhdrake.exploration.rating import (
    IgefParams,
    check_strategy,
    gpv_rating,
    igef_rating,
    rnd_rating,
    select_target,
)


def candidate_surface(
    estimate, bounds, spacing: float = 0.005, max_samples: int = 72
) -> tuple[np.ndarray, np.ndarray]:
    """Marching-cubes vertices of the estimate's zero level set in ``bounds`` (2, 3) with the
    GPIS outward normals: ``(points (K, 3), normals (K, 3))``; empty when the surface does not
    cross the box. ``spacing`` m (5 mm in Algorithm 3), at most ``max_samples`` per axis."""
    b = np.asarray(bounds, dtype=np.float64)
    res = np.clip(np.ceil((b[1] - b[0]) / spacing).astype(int) + 1, 3, max_samples)
    try:
        mesh = estimate.gpis.mesh(b, res)
    except ValueError:
        return np.empty((0, 3)), np.empty((0, 3))
    pts = np.asarray(mesh.vertices, dtype=np.float64)
    nrm = np.asarray(mesh.vertex_normals, dtype=np.float64)
    return pts, nrm


@dataclass(frozen=True, kw_only=True)
class CandidateRules:
    """Which points of the estimated surface may become touch targets (our additions to
    Algorithm 2; each can be switched off). Distances in m.

    * ``min_psi1`` (IGEF only): skip candidates whose Ψ1 is below this level: they lie so close
      to an observation that a touch adds hardly any surface (0.36: 3 cm with σ1 = 4.5 cm, 2 cm
      = r_E with σ1 = 3 cm).
      Without it Ψ3 = 1/length prefers 1 cm steps over explored surface and the fingertip
      random-walks there. None: off.
    * ``taboo_radius``: skip candidates this close to a target a touch missed by more than Δm:
      the estimate there was wrong, and re-planning it repeats the miss. 0: off.
    * ``front_tolerance`` / ``front_radius``: skip candidates more than ``front_tolerance``
      in front of the tangent plane of an observation within ``front_radius``. The thin-plate
      estimate grows sheets a few cm outside well-touched faces, and targets there are missed
      over and over; the real surface near a contact lies behind its tangent plane except in
      concavities. None: off.
    """

    min_psi1: float | None = 0.36
    taboo_radius: float = 0.02
    front_tolerance: float | None = 0.008
    front_radius: float = 0.04

    def __post_init__(self):
        if self.min_psi1 is not None and not 0.0 <= self.min_psi1 < 1.0:
            raise ValueError(
                f"CandidateRules.min_psi1: expected None or [0, 1), got {self.min_psi1!r}"
            )
        for name in ("taboo_radius", "front_tolerance"):
            v = getattr(self, name)
            if v is not None and not (np.isfinite(v) and v >= 0.0):
                raise ValueError(f"CandidateRules.{name}: expected a length ≥ 0 in m, got {v!r}")
        if not (np.isfinite(self.front_radius) and self.front_radius > 0.0):
            raise ValueError(
                f"CandidateRules.front_radius: expected a positive length in m, got "
                f"{self.front_radius!r}"
            )


def valid_candidates(pts, nrm, obs_p, obs_n, failed_targets, rules: CandidateRules) -> np.ndarray:
    """Mask (K,) of candidates neither near a missed target nor in front of a nearby
    observation (``obs_p`` / ``obs_n`` (N, 3), outward normals)."""
    keep = np.ones(len(pts), dtype=bool)
    if len(pts) == 0:
        return keep
    failed = np.asarray(failed_targets, dtype=np.float64).reshape(-1, 3)
    if len(failed) and rules.taboo_radius > 0:
        d = np.min(np.linalg.norm(pts[:, None, :] - failed[None], axis=2), axis=1)
        keep &= d > rules.taboo_radius
    if rules.front_tolerance is not None and len(obs_p):
        diff = pts[:, None, :] - obs_p[None]  # (K, N, 3)
        near = np.einsum("knj,knj->kn", diff, diff) < rules.front_radius**2
        height = np.einsum("knj,nj->kn", diff, obs_n)
        keep &= ~np.any(near & (height > rules.front_tolerance), axis=1)
    return keep


def informative_candidates(pts, obs_p, sigma1: float, min_psi1: float | None) -> np.ndarray:
    """Mask (K,) of candidates with Ψ1 (eq 3.63) ≥ ``min_psi1`` (all, if None)."""
    if min_psi1 is None or len(pts) == 0 or len(obs_p) == 0:
        return np.ones(len(pts), dtype=bool)
    d2 = np.min(np.sum((pts[:, None, :] - obs_p[None]) ** 2, axis=2), axis=1)
    return 1.0 - np.exp(-d2 / sigma1**2) >= min_psi1


@dataclass(frozen=True)
class TouchChoice:
    """RATEANDSELECTTARGET's answer: the rated candidates (K, 3) on the estimate (W, m) with
    their outward normals (K, 3) and ratings (K,), and the ``index`` of the selected one."""

    candidates: np.ndarray
    candidate_normals: np.ndarray
    ratings: np.ndarray
    index: int

    @property
    def target(self) -> np.ndarray:
        return self.candidates[self.index]

    @property
    def normal(self) -> np.ndarray:
        """Outward unit normal at the target."""
        n = self.candidate_normals[self.index]
        return n / max(float(np.linalg.norm(n)), 1e-12)


def choose_touch(
    strategy: str,
    estimate,
    obs_p,
    obs_n,
    r,
    R_WF,
    v_n,
    global_bounds,
    *,
    igef: IgefParams,
    rules: CandidateRules,
    spacing: float = 0.005,
    local: bool = True,
    failed_targets=(),
    accept=None,
    rng: np.random.Generator | None = None,
) -> TouchChoice | None:
    """RATEANDSELECTTARGET (Algorithm 2) from the touch position ``r`` / orientation ``R_WF``
    after moving along unit ``v_n``, given the observations so far ``obs_p`` / ``obs_n`` (N, 3)
    (contacts, and visual points in stage S2). The one target selection of the fingertip
    exploration (:class:`~vhdrake.systems.planners.exploration_planner.ExplorationPlanner`) and of
    touches on ARMAR-6 and in data generation.

    Candidates: marching-cubes vertices of the estimate (Algorithm 3); IGEF with ``local``
    first takes those within R0 of ``r``, then — when none is left after the rules — those in
    ``global_bounds`` (2, 3); GP-V and RND always the global ones. ``accept(points, normals)``
    → mask adds the caller's constraints (e.g. above the table, reachable). Returns None when
    the estimate has no acceptable surface."""
    check_strategy(strategy)
    obs_p = points("obs_p", obs_p) if len(obs_p) else np.empty((0, 3))
    obs_n = np.asarray(obs_n, dtype=np.float64).reshape(-1, 3)
    r = vec3("r", r)

    def pool(bounds, radius=None):
        pts, nrm = candidate_surface(estimate, bounds, spacing)
        keep = np.ones(len(pts), dtype=bool)
        if radius is not None:
            keep &= np.linalg.norm(pts - r, axis=1) < radius
        if accept is not None and len(pts):
            keep &= np.asarray(accept(pts, nrm), dtype=bool)
        pts, nrm = pts[keep], nrm[keep]
        valid = valid_candidates(pts, nrm, obs_p, obs_n, failed_targets, rules)
        if np.any(valid):
            pts, nrm = pts[valid], nrm[valid]
        return pts, nrm

    pts = np.empty((0, 3))
    if strategy == "igef" and local:
        pts, nrm = pool(np.array([r - igef.R0, r + igef.R0]), igef.R0)
        keep = informative_candidates(pts, obs_p, igef.sigma1, rules.min_psi1)
        pts, nrm = pts[keep], nrm[keep]
    if len(pts) == 0:
        pts, nrm = pool(np.asarray(global_bounds, dtype=np.float64))
        if strategy == "igef":
            keep = informative_candidates(pts, obs_p, igef.sigma1, rules.min_psi1)
            if np.any(keep):
                pts, nrm = pts[keep], nrm[keep]
    if len(pts) == 0:
        return None
    if strategy == "igef":
        ratings = igef_rating(pts, nrm, obs_p, r, v_n, R_WF, igef)
    elif strategy == "gpv":
        ratings = gpv_rating(estimate, pts)
    else:
        ratings = rnd_rating(len(pts), rng if rng is not None else np.random.default_rng())
    return TouchChoice(pts, nrm, ratings, select_target(ratings, rng))
