"""How grasp candidates are rated: the :class:`GraspRater` protocol and the ε baseline.

A rater maps the candidates planned on one surface estimate to one score each, higher meaning
a better grasp; the pipeline executes the best-scored reachable candidate. The conventional
baseline (thesis Fig 4.6) is :class:`EpsilonRater`: the planner's Ferrari–Canny ε on the
estimate. A learned metric implements the same protocol (numpy in, numpy out), so a rating
system can hold either, and tests can pass a stub.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from vhdrake.grasping.candidates import GraspCandidate
from vhdrake.surface.estimate import GpisEstimate


@runtime_checkable
class GraspRater(Protocol):
    """Scores (N,) for N candidates on ``estimate``; higher is better, finite."""

    name: str

    def __call__(
        self, estimate: GpisEstimate, candidates: Sequence[GraspCandidate]
    ) -> np.ndarray: ...


class EpsilonRater:
    """The conventional baseline: each candidate's ε (L1) on the planning mesh, as planned."""

    name = "epsilon"

    def __call__(self, estimate: GpisEstimate, candidates: Sequence[GraspCandidate]) -> np.ndarray:
        return np.array([float(c.epsilon) for c in candidates], dtype=float)


def best_candidates(scores, k: int | None = None) -> np.ndarray:
    """Indices of the candidates by decreasing score (the first ``k`` of them); ties keep
    the planning order. Raises ValueError on NaN or infinite scores."""
    scores = np.asarray(scores, dtype=float).reshape(-1)
    if not np.all(np.isfinite(scores)):
        bad = np.flatnonzero(~np.isfinite(scores))[:5].tolist()
        raise ValueError(f"scores: expected finite values, got non-finite at indices {bad}")
    order = np.argsort(-scores, kind="stable")
    return order if k is None else order[: max(int(k), 0)]
