"""Evaluation scenes of the learned grasp metric (issue 12 §5, Fig 4.7): one task per scene.

A scene of **any** object (a test object, a library name or a mesh file) is made exactly as
the training data generator makes one (:meth:`GraspDataWorker.scene_arrays
<vhdrake.experiments.grasp_data.GraspDataWorker.scene_arrays>`: S1 render, 0…5 S2 touches, the
fused GPIS with the scene priors, the S4 candidates, the ground-truth P(FC) with the table and
the planner's ε, the 64³ feature lattice), but at the object's nominal scale and without the
generator's training-split check (the generator's ``run`` keeps refusing non-training
objects). Its yaw and touch count are drawn from ``default_rng([seed, crc32(object), k, 0])``
(k: the orientation; ``MetricEvalTask.touches`` fixes the count instead, for Table 4.5), its
sensing/planning/labels from ``default_rng([seed, index, 1])`` with
``index = crc32(object) % 2**20 * 64 + k``, so a scene regenerates alone and the scenes of one
orientation with different touch counts share the yaw and the sensing seeds.

Every candidate is then rated by both metrics: the planner's ε on the estimate (the baseline)
and P_G of :class:`~vhdrake.learning.rater.LearnedRater` (its ``rate_lattice`` on the scene's
lattice, the frame E at the GPIS mesh centre — the features the network was trained on).
"""

from __future__ import annotations

import math
import time
import zlib
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from vhdrake.experiments.grasp_data import GraspDataWorker, SceneTask
from vhdrake.experiments.grasp_data_store import PLANNER_IDS
from vhdrake.experiments.tasks import Task

PLANNER_NAMES = {v: k for k, v in PLANNER_IDS.items()}


@dataclass(frozen=True, kw_only=True)
class MetricEvalTask(Task):
    """One evaluation scene (``GraspMetricEvalWorker``)."""

    object: str  # library name or absolute mesh path
    orientation: int  # k of the object's orientations (no unit)
    seed: int  # root seed (no unit)
    num_candidates: int = 800  # S4 candidates (count)
    n_samples: int = 16  # pose perturbations per P(FC) label (count)
    max_touches: int = 5  # S2 touches drawn uniformly from 0…max_touches (count)
    # Exactly this many S2 touches instead (Table 4.5: the same orientation with 0…5 touches);
    # the yaw and the sensing seeds stay those of the orientation. None: drawn (count)
    touches: int | None = None

    def __post_init__(self):
        t = self.touches
        if t is not None and (isinstance(t, bool) or not isinstance(t, int) or t < 0):
            raise ValueError(f"touches: expected an integer ≥ 0 or None, got {t!r}")
        for name, low in (
            ("orientation", 0),
            ("seed", 0),
            ("num_candidates", 1),
            ("n_samples", 1),
            ("max_touches", 0),
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"{name}: expected an integer ≥ {low}, got {v!r}")


def scene_task(task: MetricEvalTask) -> SceneTask:
    """The generator's :class:`SceneTask` of an evaluation scene (see the module docstring);
    lattice, margin, priors and planner as the generator's defaults."""
    tag = zlib.crc32(task.object.encode())
    rng = np.random.default_rng([task.seed, tag, task.orientation, 0])
    yaw = float(rng.uniform(0.0, 2 * math.pi))
    n_touches = int(rng.integers(task.max_touches + 1))
    if task.touches is not None:
        n_touches = task.touches
    return SceneTask(
        out="",
        index=(tag % 2**20) * 64 + task.orientation,
        root_seed=task.seed,
        object=task.object,
        scale=1.0,
        yaw=yaw,
        n_touches=n_touches,
        num_candidates=task.num_candidates,
        n_samples=task.n_samples,
        lattice=64,
        margin=0.15,
    )


class GraspMetricEvalWorker(GraspDataWorker):
    """The generator's worker plus the learned rater (loaded once, one torch thread)."""

    def __init__(self, weights: str | None = None):
        super().__init__(sdf_cache=1)
        from vhdrake.learning.rater import LearnedRater

        self.rater = LearnedRater.load(weights, threads=1)

    def run(self, task: MetricEvalTask | dict) -> dict:
        """Build, label and rate one scene; returns per-candidate P(FC), ε, P_G, planner."""
        task = MetricEvalTask.from_dict(task)
        st = scene_task(task)
        t: dict[str, float] = {}
        arrays, meta = self.scene_arrays(st, t)
        n = len(arrays["pfc"])
        p_g = np.zeros(0)
        if n:
            t0 = time.perf_counter()
            cands = [
                SimpleNamespace(X_WT=np.vstack([pose, [0, 0, 0, 1]]), preshape_tendon=pre)
                for pose, pre in zip(
                    arrays["pose_W"], arrays["preshape_tendon"].astype(float), strict=True
                )
            ]
            p_g = self.rater.rate_lattice(arrays, arrays["X_WE"][:3, 3], cands)
            t["rate"] = time.perf_counter() - t0
        return dict(
            object=task.object,
            orientation=task.orientation,
            yaw=st.yaw,
            n_touches=st.n_touches,
            status=meta["status"],
            num_touches=meta["num_touches"],
            num_candidates=n,
            pfc=[float(x) for x in arrays["pfc"]],
            epsilon=[float(x) for x in arrays["epsilon"]],
            p_g=[float(x) for x in p_g],
            planner=[PLANNER_NAMES[int(x)] for x in arrays["planner"]],
            time_s={k: float(v) for k, v in t.items()},
        )
