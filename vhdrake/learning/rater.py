"""The learned grasp metric as a :class:`~vhdrake.grasping.rating.GraspRater`.

:class:`LearnedRater` rates the candidates planned on one :class:`GpisEstimate` exactly the
way the training data were featurised (:mod:`vhdrake.experiments.grasp_data`): the feature
lattice (:func:`~vhdrake.learning.features.feature_lattice`, 64³, 15 cm margin) over the
estimate's fused points (its visual and tactile GPIS points, without support-prior points),
the grasp-aligned grid of every candidate resampled from it, the candidate's TCP pose in the
estimate frame E (origin at the GPIS mesh's centre, :func:`~vhdrake.grasping.sdf.mesh_centre`,
axes of W) and its pre-shape tendons, through the network → P_G in [0, 1] per candidate.

:meth:`LearnedRater.load` reads weights written by :mod:`vhdrake.learning.training` (default:
the shipped ``models/grasp_metric/grasp_metric.pt``, found like every model file through
:func:`vhdrake.core.resources.models_dir`). ``last_timing`` holds the wall times (s) of the
last call: ``lattice`` (GPIS mean on 64³ points; ~0 when the same estimate object was rated
by the previous call, whose lattice is kept), ``features``, ``net``.
"""

from __future__ import annotations

import time
import weakref
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from vhdrake.core.resources import models_dir
from vhdrake.grasping.candidates import GraspCandidate, candidate_poses, candidate_preshapes
from vhdrake.grasping.rating import (
    LABELS,
    RATER_NAMES,
    EpsilonRater,
    RobustnessRater,
    check_label,
    envelope_first,
    label_of,
)
from vhdrake.grasping.sdf import mesh_centre
from vhdrake.learning.features import (
    FeatureParams,
    encode_lattice,
    feature_lattice,
    fused_points,
    grasp_grids,
)
from vhdrake.learning.network import GraspMetricNet
from vhdrake.learning.training import WEIGHTS, load_weights, native_bf16, predict
from vhdrake.surface.estimate import GpisEstimate

MODEL_SUBDIR = "grasp_metric"  # models/grasp_metric/ holds the shipped weights
LATTICE_POINTS = 64  # as GraspDataConfig.lattice (the data the shipped weights saw)
LATTICE_MARGIN = 0.15  # m, as GraspDataConfig.margin


def default_weights_path() -> Path:
    """``models/grasp_metric/grasp_metric.pt`` (checkout) or its copy inside the wheel."""
    return models_dir() / MODEL_SUBDIR / WEIGHTS


class LearnedRater:
    """P_G of each candidate from the trained network (higher is better, in [0, 1]).

    Args:
        model: the network (put in eval mode here).
        features: the grid encoding the model was trained with.
        lattice_points, lattice_margin: the scene lattice (count per axis, m).
        bf16: run the network under CPU bf16 autocast (None: where the CPU has it natively,
            :func:`~vhdrake.learning.training.native_bf16`).
        batch: candidates per network call.
        threads: torch intra-op threads during a call (None: leave as set).
        output: what rates: ``"pfc"`` (P_G, the thesis's metric; name "learned"),
            ``"pfc_env"`` (the P(FC_env) head of a network trained with it; "learned_env") or
            ``"env_first"`` (both heads through
            :func:`~vhdrake.grasping.rating.envelope_first`; "learned_env_first").
    """

    def __init__(
        self,
        model: GraspMetricNet,
        features: FeatureParams,
        *,
        lattice_points: int = LATTICE_POINTS,
        lattice_margin: float = LATTICE_MARGIN,
        bf16: bool | None = None,
        batch: int = 200,
        threads: int | None = None,
        info: dict | None = None,
        output: str = "pfc",
    ):
        if not (isinstance(lattice_points, int) and 2 <= lattice_points <= 256):
            raise ValueError(f"lattice_points: expected an integer in 2…256, got {lattice_points}")
        if not (0 < lattice_margin <= 1):
            raise ValueError(f"lattice_margin: expected (0, 1] m, got {lattice_margin}")
        if lattice_margin < features.distance_max:
            raise ValueError(
                f"lattice_margin: {lattice_margin} m < distance_max {features.distance_max} m "
                "(the distance outside the lattice would not be the truncated value)"
            )
        if batch < 1:
            raise ValueError(f"batch: expected ≥ 1 candidates per call, got {batch}")
        heads = ("pfc", "pfc_env") if check_label(output) == "env_first" else (output,)
        self._columns = [model.config.output_index(h) for h in heads]
        self.output = output
        self.name = "learned" + LABELS[output]
        self.model = model.eval()
        self.features = features
        self.lattice_points, self.lattice_margin = int(lattice_points), float(lattice_margin)
        self.bf16 = native_bf16() if bf16 is None else bool(bf16)
        self.batch, self.threads = int(batch), threads
        self.info = dict(info or {})
        self.last_timing: dict[str, float] = {}
        self._last_lattice: tuple | None = None  # (weakref to the estimate, its lattice)

    @classmethod
    def load(cls, path=None, **kwargs) -> LearnedRater:
        """The rater with the weights at ``path`` (default :func:`default_weights_path`);
        raises ValueError naming the path when the file is missing or corrupt."""
        path = Path(path) if path is not None else _default_or_error()
        model, features, info = load_weights(path)
        return cls(model, features, info=dict(info, path=str(path)), **kwargs)

    def lattice(self, estimate: GpisEstimate) -> dict:
        """The estimate's feature lattice (the members :func:`feature_lattice` returns)."""
        return feature_lattice(
            estimate, fused_points(estimate), self.lattice_points, self.lattice_margin
        )

    def __call__(self, estimate: GpisEstimate, candidates: Sequence[GraspCandidate]) -> np.ndarray:
        candidates = list(candidates)
        self.last_timing = {}
        if not candidates:
            return np.zeros(0)
        if estimate.mesh is None:
            raise ValueError(
                f"estimate: expected a mesh (the frame E is its centre), {estimate.status}"
            )
        t0 = time.perf_counter()
        cached = self._last_lattice
        if cached is not None and cached[0]() is estimate:
            lat = cached[1]  # the same estimate again (e.g. the top-k first, then the rest)
        else:
            lat = self.lattice(estimate)
            self._last_lattice = (weakref.ref(estimate), lat)
        t1 = time.perf_counter()
        return self.rate_lattice(lat, mesh_centre(estimate.mesh), candidates, t1 - t0)

    def rate_lattice(self, lat: dict, centre_W, candidates, lattice_s: float = 0.0) -> np.ndarray:
        """P_G of ``candidates`` given a precomputed lattice and the frame E's origin (W, m)."""
        threads = torch.get_num_threads()
        if self.threads is not None:
            torch.set_num_threads(self.threads)
        try:
            t1 = time.perf_counter()
            enc = encode_lattice(lat["lattice_distance"], lat["lattice_potential"], self.features)
            X_WT = candidate_poses(list(candidates), "W")[:, :3, :]
            pose_E = X_WT.copy()
            pose_E[:, :, 3] -= np.asarray(centre_W, float).reshape(3)
            pre = torch.as_tensor(candidate_preshapes(list(candidates)), dtype=torch.float32)
            pose = torch.as_tensor(pose_E, dtype=torch.float32)
            t_feat = t_net = 0.0
            out = []
            for i in range(0, len(X_WT), self.batch):
                ta = time.perf_counter()
                grid = grasp_grids(
                    enc,
                    lat["lattice_origin"],
                    float(lat["lattice_spacing"]),
                    X_WT[i : i + self.batch],
                    self.features,
                    workers=torch.get_num_threads(),
                )
                tb = time.perf_counter()
                sl = slice(i, i + self.batch)
                prob = predict(self.model, grid, pose[sl], pre[sl], self.bf16)
                out.append(prob[:, self._columns].numpy())
                t_net += time.perf_counter() - tb
                t_feat += tb - ta
            self.last_timing = dict(
                lattice=lattice_s,
                features=t_feat + (time.perf_counter() - t1 - t_feat - t_net),
                net=t_net,
            )
        finally:
            torch.set_num_threads(threads)
        probs = np.concatenate(out).astype(np.float64)
        if self.output == "env_first":  # columns: P(FC), P(FC_env)
            return envelope_first(probs[:, 0], probs[:, 1])
        return probs[:, 0]


def _default_or_error() -> Path:
    try:
        return default_weights_path()
    except FileNotFoundError as err:
        raise ValueError(f"grasp metric weights: models folder not found ({err})") from err


def rater_by_name(name: str, support_z: float | None = None):
    """The rater an app or benchmark names: ``"epsilon"`` (the planner's ε, the thesis's
    baseline), ``"robust"`` (P(FC) on the estimate, the table at ``support_z`` m),
    ``"robust_env"`` (its P(FC_env) variant), ``"learned"`` (the shipped network,
    :meth:`LearnedRater.load`), ``"learned_env"`` (its P(FC_env) head), or ``"robust_env_first"``
    / ``"learned_env_first"`` (both labels through
    :func:`~vhdrake.grasping.rating.envelope_first`). Raises ValueError for another name,
    missing weights or weights without the head it needs."""
    if name == "epsilon":
        return EpsilonRater()
    if (label := label_of(name, "robust")) is not None:
        return RobustnessRater(support_z=support_z, label=label)
    if (label := label_of(name, "learned")) is not None:
        return LearnedRater.load(output=label)
    raise ValueError(f"rater: expected one of {', '.join(RATER_NAMES)}, got {name!r}")
