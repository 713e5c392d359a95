"""How grasp candidates are rated: the :class:`GraspRater` protocol and the ε baseline.

A rater maps the candidates planned on one surface estimate to one score each, higher meaning
a better grasp; the pipeline executes the best-scored reachable candidate. The conventional
baseline (thesis Fig 4.6) is :class:`EpsilonRater`: the planner's Ferrari–Canny ε on the
estimate. :class:`RobustnessRater` rates by the candidates' P(FC) on the estimate (the
label's pose perturbations, closed on the estimate's mesh instead of the ground truth): a
stronger analytic baseline, not in the thesis. With ``label="pfc_env"`` it rates by the
P(FC_env) variant instead (force closure with a palm, proximal or medial contact), the label
that predicts a physical lift of the underactuated hand better (docs/results/label_validity.md);
with ``label="env_first"`` by :func:`envelope_first`, which puts the candidates of high
P(FC_env) first and orders the others by P(FC). A learned metric implements the same protocol
(numpy in, numpy out), so a rating system can hold any of them, and tests can pass a stub.
:class:`FootprintFirst` wraps any of them to try the footprint family
(:mod:`vhdrake.grasping.footprint`) first. :class:`GroundTruthRater` rates by the label on the
true mesh: a benchmark's upper bound, not a rater a robot can have.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from vhdrake.grasping.candidates import GraspCandidate, candidate_poses, candidate_preshapes
from vhdrake.grasping.hand import HandModel
from vhdrake.grasping.quality import force_closure_labels
from vhdrake.grasping.sdf import MeshSdf
from vhdrake.grasping.support import SupportPlane
from vhdrake.surface.estimate import GpisEstimate

# the raters an app can name (built by vhdrake.learning.rater.rater_by_name; the learned ones
# need torch, so the names live here, where benchmark tasks can check them without it)
RATER_NAMES = (
    "epsilon",
    "robust",
    "learned",
    "robust_env",
    "learned_env",
    "robust_env_first",
    "learned_env_first",
)
# what a P(FC)-family rater ranks by, and the suffix of its name ("robust" + "_env", …)
LABELS = {"pfc": "", "pfc_env": "_env", "env_first": "_env_first"}
# P(FC_env) from which envelope_first ranks a candidate above all others: with the label on
# the true mesh, the pipeline's chosen grasps at P(FC_env) ≥ 0.9 lifted 4 of 5 on training
# objects, the others 2 of 7 (docs/results/execution.md, "What perfect rating would gain")
ENV_FIRST_THRESHOLD = 0.9


def envelope_first(pfc, pfc_env, threshold: float = ENV_FIRST_THRESHOLD) -> np.ndarray:
    """Scores (N,) that rank candidates with P(FC_env) ≥ ``threshold`` first, by P(FC_env)
    (score 1 + P(FC_env)), and then the others by P(FC) (score P(FC) ≤ 1): an enveloping
    grasp where one is likely, otherwise the most robust fingertip grasp."""
    pfc = np.asarray(pfc, dtype=float).reshape(-1)
    pfc_env = np.asarray(pfc_env, dtype=float).reshape(-1)
    if pfc.shape != pfc_env.shape:
        raise ValueError(f"pfc_env: expected {pfc.shape} values like pfc, got {pfc_env.shape}")
    if not 0.0 < threshold <= 1.0:
        raise ValueError(f"threshold: expected a probability in (0, 1], got {threshold!r}")
    return np.where(pfc_env >= threshold, 1.0 + pfc_env, pfc)


def check_label(label: str) -> str:
    """``label`` if it is one of :data:`LABELS`, else ValueError naming it."""
    if label not in LABELS:
        raise ValueError(f"label: expected one of {tuple(LABELS)}, got {label!r}")
    return label


def label_of(name: str, base: str) -> str | None:
    """The label of the rater ``name`` of family ``base`` ("robust", "learned", "oracle"):
    ``label_of("robust_env", "robust") == "pfc_env"``; None when ``name`` is not of it."""
    return next((k for k, suffix in LABELS.items() if name == base + suffix), None)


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


class RobustnessRater:
    """P(FC) of each candidate on the estimate's mesh (``n_samples`` pose perturbations as
    in the labels, the hand closed on the estimate, the table ``support_z`` m as an
    obstacle), or with ``label`` "pfc_env" its P(FC_env) or with "env_first" the
    :func:`envelope_first` score of both, plus 10⁻³ × ε to order ties. Seeded, so one
    estimate gives one rating. ``name``: "robust" + the label's suffix (:data:`LABELS`)."""

    base_name = "robust"

    def __init__(
        self,
        hand: HandModel | None = None,
        support_z: float | None = None,
        n_samples: int = 16,
        seed: int = 0,
        label: str = "pfc",
    ):
        if not (isinstance(n_samples, int | np.integer) and n_samples >= 1):
            raise ValueError(f"n_samples: expected an integer ≥ 1, got {n_samples!r}")
        if support_z is not None and not np.isfinite(support_z):
            raise ValueError(f"support_z: expected a table height in m or None, got {support_z}")
        self.hand = hand or HandModel()
        self.support = None if support_z is None else SupportPlane.table(float(support_z))
        self.n_samples, self.seed = int(n_samples), int(seed)
        self.label = check_label(label)
        self.name = self.base_name + LABELS[self.label]

    def __call__(self, estimate: GpisEstimate, candidates: Sequence[GraspCandidate]) -> np.ndarray:
        eps = EpsilonRater()(estimate, candidates)
        if not len(candidates):
            return eps
        if estimate.mesh is None:
            raise ValueError(f"estimate: expected a mesh to rate on ({estimate.status})")
        labels = force_closure_labels(
            self.hand,
            self._sdf(estimate),
            candidate_poses(list(candidates), "W"),
            self.n_samples,
            rng=self.seed,
            preshape=candidate_preshapes(list(candidates)),
            support=self.support,
        )
        pfc, pfc_env = labels[0], labels[1]
        if self.label == "env_first":
            return envelope_first(pfc, pfc_env) + 1e-3 * eps
        return (pfc_env if self.label == "pfc_env" else pfc) + 1e-3 * eps

    def _sdf(self, estimate: GpisEstimate) -> MeshSdf:
        """The mesh the candidates are closed on: the estimate's."""
        return MeshSdf.from_mesh(estimate.mesh)


class GroundTruthRater(RobustnessRater):
    """A diagnostic, not a rater a robot can have: each candidate's training label itself,
    P(FC) (or the ``label`` variant) on the object's **true** mesh, placed with :meth:`place`
    before each scene (a benchmark knows it), plus 10⁻³ × ε. It is what a perfect learned
    metric would predict, so a pipeline run with it bounds what better rating can gain.
    ``name``: "oracle" + the label's suffix."""

    base_name = "oracle"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._true: MeshSdf | None = None

    def place(self, mesh_W) -> None:
        """The object's true mesh in W (a ``trimesh.Trimesh``) for the scenes rated next."""
        self._true = MeshSdf.from_mesh(mesh_W)

    def _sdf(self, estimate: GpisEstimate) -> MeshSdf:
        if self._true is None:
            raise ValueError(f"{self.name}: no true mesh placed (call place(mesh_W) first)")
        return self._true


class FootprintFirst:
    """Footprint grasps first, in their planned (preference) order, then the other candidates
    by ``rater``: a footprint grasp scores above every other candidate (the kinematic
    closing behind ε, P(FC) and the learned metric rates the family low although the
    simulated hand lifts with it; docs/results/execution.md, "Footprint grasps"). ``name``:
    the base rater's name + "+footprint"."""

    def __init__(self, rater: GraspRater):
        self.rater = rater
        self.name = f"{rater.name}+footprint"

    def __call__(self, estimate: GpisEstimate, candidates: Sequence[GraspCandidate]) -> np.ndarray:
        scores = np.asarray(self.rater(estimate, candidates), dtype=float)
        fp = np.flatnonzero([c.planner == "footprint" for c in candidates])
        if len(fp):
            top = float(scores.max()) if len(scores) else 0.0
            scores = scores.copy()
            scores[fp] = top + 1.0 + (len(fp) - np.arange(len(fp))) / len(fp)
        return scores


def best_candidates(scores, k: int | None = None) -> np.ndarray:
    """Indices of the candidates by decreasing score (the first ``k`` of them); ties keep
    the planning order. Raises ValueError on NaN or infinite scores."""
    scores = np.asarray(scores, dtype=float).reshape(-1)
    if not np.all(np.isfinite(scores)):
        bad = np.flatnonzero(~np.isfinite(scores))[:5].tolist()
        raise ValueError(f"scores: expected finite values, got non-finite at indices {bad}")
    order = np.argsort(-scores, kind="stable")
    return order if k is None else order[: max(int(k), 0)]
