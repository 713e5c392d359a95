"""The conventional baseline of Fig 4.6 as a runner worker: one scene → ε and P(FC) per candidate.

For a :class:`~vhdrake.experiments.tasks.CandidateTask` the worker places the ground-truth
object on the table at a random yaw, takes ~100 visual points from the station's head camera
(S1) and one touch on the unseen back from the next-best-touch planner (S2, executed
geometrically) — with ``inputs="standin"`` the geometric stand-ins of
:mod:`vhdrake.station.grasp_scene` instead — fuses them into one GPIS (§4.2.3; with ``priors``
S2 and the GPIS also use the scene priors of ``apps/bench_fusion.py --priors``:
:func:`vhdrake.station.grasp_scene.prior_gpis` and the camera's free space near the visual
points and touches), plans candidates on the estimate's mesh (both planners, §4.2.4; with
``plan_on="ground_truth"`` on the true mesh instead, a control without estimation error),
labels every candidate with P(FC) on the ground-truth mesh (Weisz & Allen, §4.3.2) and, from
the same closings, with the P(FC_env) variant
(:func:`~vhdrake.grasping.quality.force_closure_labels`). It returns the planner's ε, P(FC),
P(FC_env), planner and pre-shape per candidate, and the time spent on each stage; the label
throughput is labels per second of one process (= one core; the worker pins BLAS to 1 thread),
both per wall-clock second and per CPU second of the process (``time.process_time``), which
does not drop when other processes share the core.

Used by ``apps/bench_candidates.py`` through :func:`vhdrake.experiments.runner.run_tasks` as
``"vhdrake.experiments.candidate_worker:CandidateBenchWorker"``.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from vhdrake.experiments.tasks import CandidateTask
from vhdrake.grasping.candidates import (
    PlannerParams,
    candidate_poses,
    candidate_preshapes,
    plan_candidates,
)
from vhdrake.grasping.hand import HandModel
from vhdrake.grasping.quality import force_closure_labels
from vhdrake.grasping.sdf import MeshSdf
from vhdrake.grasping.support import SupportPlane
from vhdrake.station.grasp_scene import (
    TABLE_HEIGHT,
    free_space_evidence,
    make_scene,
    prior_gpis,
    sense_scene,
)
from vhdrake.surface.estimate import GpisParams, estimate_surface


def single_thread_blas() -> None:
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except Exception:  # noqa: BLE001 (optional; throughput numbers then include BLAS threads)
        pass


def planner_params(task: CandidateTask) -> PlannerParams:
    """The task's :class:`PlannerParams`: defaults, ``task.planner`` overrides (lists become
    tuples), ``task.num_candidates``. Raises ValueError naming an unknown field."""
    over = dict(task.planner or {})
    names = {f.name for f in dataclasses.fields(PlannerParams)}
    if unknown := sorted(set(over) - names):
        raise ValueError(f"planner: unknown PlannerParams fields {unknown}")
    if "aim_offsets" in over:
        over["aim_offsets"] = tuple(tuple(float(x) for x in a) for a in over["aim_offsets"])
    if "preshapes" in over:
        over["preshapes"] = {k: tuple(v) for k, v in over["preshapes"].items()}
    return PlannerParams(**over, num_candidates=task.num_candidates)


class CandidateBenchWorker:
    """Builds the hand once and caches one ground-truth SDF per object."""

    def __init__(self):
        single_thread_blas()
        self.hand = HandModel()
        self._sdf: dict[str, tuple[MeshSdf, float]] = {}

    def ground_truth_sdf(self, obj) -> tuple[MeshSdf, float]:
        if obj.name not in self._sdf:
            t = time.perf_counter()
            sdf = MeshSdf.from_mesh(obj.mesh)
            self._sdf[obj.name] = (sdf, time.perf_counter() - t)
        return self._sdf[obj.name]

    def run(self, task: CandidateTask | dict) -> dict:
        task = CandidateTask.from_dict(task)
        rng = np.random.default_rng([int(task.seed), int(task.orientation)])
        yaw = float(rng.uniform(0, 2 * np.pi))
        t0 = time.perf_counter()
        if task.inputs == "station":
            scene = sense_scene(task.object, yaw, rng, n_touches=task.n_touches, priors=task.priors)
        else:
            scene = make_scene(
                task.object, yaw, rng, n_visual=task.n_visual, n_touches=task.n_touches
            )
        t1 = time.perf_counter()
        table_z = getattr(scene, "table_z", None)
        table_z = TABLE_HEIGHT if table_z is None else table_z
        gpis, free = GpisParams(), {}
        if task.priors:  # as bench_fusion --priors: free space near the visual points + touches
            gpis = prior_gpis(gpis, table_z)
            known = np.vstack([scene.visual_points, scene.contact_points])
            free = free_space_evidence(scene.view, known, table_z)
        est = estimate_surface(
            scene.visual_points,
            scene.visual_normals,
            scene.contact_points,
            scene.contact_normals,
            gpis,
            **free,
        )
        t2 = time.perf_counter()
        if task.plan_on == "estimate" and est.mesh is None:
            raise RuntimeError(f"{task.object}: no GPIS mesh ({est.status})")
        mesh = est.mesh if task.plan_on == "estimate" else scene.mesh_W
        params = planner_params(task)
        table = SupportPlane.table(table_z) if task.table else None
        cands = plan_candidates(mesh, params, self.hand, rng, X_WO=scene.X_WO, support=table)
        t3 = time.perf_counter()
        sdf, sdf_s = self.ground_truth_sdf(scene.object_model)
        t4, c4 = time.perf_counter(), time.process_time()
        pfc, pfc_env = force_closure_labels(
            self.hand,
            sdf,
            candidate_poses(cands, "O"),
            task.n_samples,
            rng=rng,
            preshape=candidate_preshapes(cands),
            support=None if table is None else table.in_frame(scene.X_WO),
        )
        t5, c5 = time.perf_counter(), time.process_time()
        return dict(
            object=task.object,
            yaw=yaw,
            inputs=task.inputs,
            num_visual=len(scene.visual_points),
            num_touches=len(scene.contact_points),
            num_candidates=len(cands),
            epsilon=[round(c.epsilon, 6) for c in cands],
            pfc=[float(p) for p in pfc],
            pfc_env=[float(p) for p in pfc_env],
            planner=[c.planner for c in cands],
            preshape=[c.preshape for c in cands],
            time_scene_s=t1 - t0,
            time_gpis_s=t2 - t1,
            time_plan_s=t3 - t2,
            time_gt_sdf_s=sdf_s,
            time_labels_s=t5 - t4,
            cpu_labels_s=c5 - c4,
            labels_per_s=len(cands) / max(t5 - t4, 1e-9),
            labels_per_cpu_s=len(cands) / max(c5 - c4, 1e-9),
        )
