"""Footprint grasps executed with physics (S6 alone) and labelled on the true mesh.

For one :class:`~vhdrake.experiments.tasks.FootprintTask` the worker places the object on the
table of the main app's scenario (``grasp.yaml``) at a random placement
(:func:`~vhdrake.experiments.execution_worker.placement`), takes the footprint grasp of the
task's (reach, depth, min height) on the centre line of the object's **true** footprint
(:func:`~vhdrake.grasping.footprint.mesh_footprint_poses`: straight down, fingers along the
footprint's minor axis) that the right arm reaches (either finger direction), labels it on the
true mesh with the table (P(FC) and P(FC_env), 16 perturbations) and executes it with
:class:`~vhdrake.station.grasp_execution.GraspExecution`: the hand pre-shaped, the
:data:`KEY_POINTS` of the task's closing, lifted 10 cm, held 1 s, judged on the ground truth.

The station of an object and its placement are cached per worker, so sort tasks by (object,
placement). Used by ``apps/bench_footprint.py`` through
:func:`vhdrake.experiments.runner.run_tasks` as
``"vhdrake.experiments.footprint_worker:FootprintWorker"``.
"""

from __future__ import annotations

import copy

import numpy as np

from vhdrake import objects
from vhdrake.control.grasp_trajectory import (
    COORDINATED_KEY_POINTS,
    NAIVE_KEY_POINTS,
    GraspKeyPoints,
)
from vhdrake.experiments.execution_worker import placement
from vhdrake.experiments.tasks import FootprintTask
from vhdrake.grasping.candidates import PlannerParams
from vhdrake.grasping.footprint import FootprintParams, mesh_footprint_poses
from vhdrake.grasping.hand import HandModel
from vhdrake.grasping.quality import force_closure_labels
from vhdrake.grasping.sdf import MeshSdf
from vhdrake.grasping.support import SupportPlane
from vhdrake.station import SCENARIO_DIR, load_scenario
from vhdrake.station.grasp_execution import GraspExecution
from vhdrake.station.grasp_pipeline import set_grasp_object

DESCENT = 0.05  # m, the "descend" closing's last stretch to the grasp pose
KEY_POINTS = {
    # the pipeline's way (DESCEND, then GRASP): the last DESCENT m down to the pose in 1 s,
    # then the naive close; the others start at the pose
    "descend": GraspKeyPoints(
        times=(0.0, 1.0, 1.05, 2.5),
        finger=(0.0, 0.0, 1.0, 1.0),
        thumb=(0.0, 0.0, 1.0, 1.0),
        advance=(0.0, DESCENT, DESCENT, DESCENT),
        pitch=(0.0, 0.0, 0.0, 0.0),
    ),
    "naive": NAIVE_KEY_POINTS,
    "coordinated": COORDINATED_KEY_POINTS,
}
PRESHAPES = PlannerParams().preshapes  # name -> (finger, thumb) tendon fractions
N_SAMPLES = 16  # pose perturbations per label (the training labels' count)


class FootprintWorker:
    """Executes one footprint grasp per task. A task's record: the task's object, placement
    and grid cell, ``status`` ("executed", "no pose": the object has no footprint grasp of
    that cell, or "unreachable"), and for an executed grasp the TCP height above the table
    (m), the verdict (``lifted``, ``failure``, ``rise_m``, ``reach_error_m``, the hand links
    in contact, ``wall_s``) and its labels ``pfc`` and ``pfc_env``."""

    def __init__(self):
        self._base = load_scenario(SCENARIO_DIR / "grasp.yaml")
        self._hand = HandModel.armar6_right()
        self._station: tuple = (None, None)  # ((object, close), (GraspExecution, MeshSdf))
        self._placed: tuple = (None, None)  # ((object, seed, placement), (X_WO, mesh in W))

    def _execution(self, task: FootprintTask) -> tuple[GraspExecution, MeshSdf]:
        key = (task.object, task.close)
        if self._station[0] != key:
            s = copy.deepcopy(self._base)
            set_grasp_object(s, task.object)
            ex = GraspExecution(s, key_points=KEY_POINTS[task.close])
            self._station = key, (ex, MeshSdf.from_mesh(ex.station.info.object_model.mesh))
        return self._station[1]

    def _placement(self, task: FootprintTask, ex: GraspExecution):
        key = (task.object, task.seed, task.placement)
        if self._placed[0] != key:
            model = ex.station.info.object_model
            place = placement(task.seed, task.placement, self._base.object.xy)
            X_WO = objects.resting_pose(
                model,
                x=place.xy[0],
                y=place.xy[1],
                z_surface=self._base.table.top_height,
                yaw=np.radians(place.yaw_deg),
            )
            mesh = model.mesh.copy()
            mesh.apply_transform(X_WO.GetAsMatrix4())
            self._placed = key, (X_WO, mesh)
        return self._placed[1]

    def run(self, task: FootprintTask | dict) -> dict:
        task = FootprintTask.from_dict(task)
        if task.preshape not in PRESHAPES:
            raise ValueError(f"preshape: expected one of {list(PRESHAPES)}, got {task.preshape!r}")
        ex, sdf = self._execution(task)
        X_WO, mesh = self._placement(task, ex)
        top = self._base.table.top_height
        table = SupportPlane.table(top)
        rec = dict(
            object=task.object,
            placement=task.placement,
            reach=task.reach,
            depth=task.depth,
            min_height=task.min_height,
            preshape=task.preshape,
        )
        fp = FootprintParams(
            reach=task.reach,
            depth=task.depth,
            min_height=task.min_height,
            along=(0.0,),
            yaws_deg=(0.0,),
        )
        poses = mesh_footprint_poses(mesh, table, fp)
        chosen = next(((X, q) for X in poses if (q := ex.arm_positions(X)) is not None), None)
        if chosen is None:
            return dict(rec, status="no pose" if len(poses) == 0 else "unreachable")
        X, q = chosen
        pre = PRESHAPES[task.preshape]
        X_OW = np.linalg.inv(X_WO.GetAsMatrix4())
        seeds = [task.seed, task.placement, round(1e3 * task.reach), round(1e3 * task.depth)]
        pfc, env = force_closure_labels(
            self._hand,
            sdf,
            (X_OW @ X)[None],
            N_SAMPLES,
            rng=np.random.default_rng(seeds),
            preshape=pre,
            support=table.in_frame(X_WO.GetAsMatrix4()),
        )
        r = ex.run(X, pre, X_WO=X_WO, q_arm=q)
        return dict(
            rec,
            status="executed",
            tcp_height_m=float(X[2, 3] - top),
            lifted=bool(r.lifted),
            failure=r.failure,
            rise_m=r.rise_m,
            reach_error_m=r.reach_error_m,
            pfc=float(pfc[0]),
            pfc_env=float(env[0]),
            contacts=sorted(r.contacts),
            wall_s=r.wall_s,
        )
