"""GraspRating: scores grasp candidates on the surface estimate with a rater (S5)."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Context, DiagramBuilder, LeafSystem

from vhdrake.grasping.rating import EpsilonRater, GraspRater
from vhdrake.surface.estimate import GpisEstimate


class GraspRating(LeafSystem):
    """Holds one :class:`~vhdrake.grasping.rating.GraspRater` (default the ε baseline) and
    scores the candidates it is given.

    Input ports:
        candidates: ``list[GraspCandidate]`` (``GraspPlanner.candidates``).
        estimate: ``GpisEstimate`` the candidates were planned on (W, m).
    Output ports:
        scores: ``np.ndarray`` (N,) of finite scores, one per candidate, higher is better
            (empty for no candidates).

    The output is computed on demand and cached until an input changes; the rater itself
    holds no state, so a Context determines the scores.
    """

    def __init__(self, rater: GraspRater | None = None):
        super().__init__()
        rater = rater or EpsilonRater()
        if not isinstance(rater, GraspRater):
            raise ValueError(
                f"rater: expected a GraspRater (name, __call__), got {type(rater).__name__}"
            )
        self._rater = rater
        self._candidates_port = self.DeclareAbstractInputPort("candidates", AbstractValue.Make([]))
        self._estimate_port = self.DeclareAbstractInputPort(
            "estimate", AbstractValue.Make(GpisEstimate())
        )
        self._scores_port = self.DeclareAbstractOutputPort(
            "scores", lambda: AbstractValue.Make(np.zeros(0)), self._calc_scores
        )

    @property
    def rater(self) -> GraspRater:
        return self._rater

    def candidates_input_port(self):
        return self._candidates_port

    def estimate_input_port(self):
        return self._estimate_port

    def scores_output_port(self):
        return self._scores_port

    def _calc_scores(self, context: Context, output: AbstractValue) -> None:
        candidates = list(self._candidates_port.Eval(context))
        if not candidates:
            output.set_value(np.zeros(0))
            return
        scores = np.asarray(
            self._rater(self._estimate_port.Eval(context), candidates), dtype=float
        ).reshape(-1)
        if scores.shape != (len(candidates),) or not np.all(np.isfinite(scores)):
            raise ValueError(
                f"rater {self._rater.name!r}: expected {len(candidates)} finite scores, got "
                f"shape {scores.shape} with {int(np.sum(~np.isfinite(scores)))} non-finite"
            )
        output.set_value(scores)


def AddGraspRating(
    builder: DiagramBuilder, rater: GraspRater | None = None, name: str = "grasp_rating"
) -> GraspRating:
    """Adds a named :class:`GraspRating` to ``builder``."""
    rating = builder.AddSystem(GraspRating(rater))
    rating.set_name(name)
    return rating
