"""Pre-grasp reach on the station (S6's transit) as a runner worker: does the arm get to the
poses its IK says it can?

For an object resting at the grasp app's spot (``grasp.yaml``, camera off), grasp candidates
are planned on the true mesh with the table (:func:`reach_poses`); the top grasps (approach
within the supervisor's ``top_angle`` of straight down) whose pre-grasp pose (``pregrasp_distance``
behind the coordinated trajectory's start pose) the right arm's IK reaches within the joint
limits are the object's poses. One :class:`~vhdrake.experiments.tasks.ReachTask` commands pose
``task.pose`` to the Cartesian/null-space controller as ``X_WG_desired`` from the nominal
posture, with the candidate's pre-shape, for ``task.settle`` s, and records the TCP's position
and angle error. :data:`CONTROLLERS`: ``handoff`` (a joint at its limit that the solution drives
into it leaves the Jacobian, ``CartesianGains.limit_margin``) and ``stall`` (without).

The poses of an object and the station of an (object, controller) are cached per worker, so
sort tasks by (object, controller). Used by ``apps/bench_reach.py`` through
:func:`vhdrake.experiments.runner.run_tasks` as ``"vhdrake.experiments.reach_worker:ReachWorker"``.
"""

from __future__ import annotations

import copy

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from vhdrake.control.grasp_trajectory import COORDINATED_KEY_POINTS, grasp_trajectory_at
from vhdrake.control.reach import RightArmReach, backed_off, pose_error
from vhdrake.experiments.tasks import ReachTask
from vhdrake.grasping.candidates import PlannerParams, plan_candidates
from vhdrake.grasping.support import SupportPlane
from vhdrake.robot.fingertips import middle_fingertip
from vhdrake.station import SCENARIO_DIR, MakeVhStation, load_scenario
from vhdrake.station.build import fix_station_inputs
from vhdrake.station.grasp_pipeline import set_grasp_object
from vhdrake.systems.supervisors.grasp_supervisor_params import GraspSupervisorParams

CONTROLLERS = {"handoff": 0.01, "stall": None}  # CartesianGains.limit_margin, rad
NUM_CANDIDATES = 200  # planned per object before the top-grasp and IK filters


def reach_poses(scenario, n: int, seed: int) -> tuple[list, list]:
    """Up to ``n`` (pre-grasp pose X_WG, pre-shape tendon fractions) of top grasps on the
    scenario's object that the right arm's IK reaches, in planning order."""
    station = MakeVhStation(scenario)
    plant = station.plant()
    pctx = plant.CreateDefaultContext()
    X_WO = plant.EvalBodyPoseInWorld(pctx, station.info.object_body).GetAsMatrix4()
    mesh = station.info.object_model.mesh.copy()
    mesh.apply_transform(X_WO)
    top = scenario.table.top_height
    cands = plan_candidates(
        mesh,
        PlannerParams(num_candidates=NUM_CANDIDATES),
        rng=seed,
        support=SupportPlane.table(top),
    )
    params = GraspSupervisorParams()
    reach = RightArmReach(
        scenario.robot, middle_fingertip(plant, station.scene_graph()), table_z=top
    )
    poses, shapes = [], []
    for c in cands:
        if -c.X_WT[2, 2] < np.cos(np.radians(params.top_angle)):
            continue
        start = grasp_trajectory_at(COORDINATED_KEY_POINTS, RigidTransform(c.X_WT), 0.0).X_WD
        X_pre = backed_off(start, params.pregrasp_distance)
        if reach.solve_tcp(X_pre) is None:
            continue
        poses.append(X_pre)
        shapes.append(tuple(float(x) for x in c.preshape_tendon))
        if len(poses) >= n:
            break
    return poses, shapes


class ReachWorker:
    """Commands one pre-grasp pose per task. A task's record: object, controller, pose index
    and the TCP's errors after the settle time (``error_m``, m; ``error_rad``, rad), or
    ``error_m`` None where the object has fewer reachable poses than the task's index."""

    def __init__(self):
        self._base = load_scenario(SCENARIO_DIR / "grasp.yaml")
        self._base.camera.enabled = False
        self._poses: tuple = (None, None)  # ((object, poses, seed), (poses, pre-shapes))
        self._station: tuple = (None, None)  # ((object, controller), (station, simulator))

    def _scenario(self, name: str):
        s = copy.deepcopy(self._base)
        set_grasp_object(s, name)
        return s

    def run(self, task: ReachTask | dict) -> dict:
        task = ReachTask.from_dict(task)
        key = (task.object, task.poses, task.seed)
        if self._poses[0] != key:
            self._poses = key, reach_poses(self._scenario(task.object), task.poses, task.seed)
        poses, shapes = self._poses[1]
        rec = dict(object=task.object, controller=task.controller, pose=task.pose)
        if task.pose >= len(poses):
            return dict(rec, error_m=None, error_rad=None)
        if self._station[0] != (task.object, task.controller):
            sc = self._scenario(task.object)
            sc.controller.limit_margin = CONTROLLERS[task.controller]
            station = MakeVhStation(sc)
            self._station = (task.object, task.controller), (station, Simulator(station))
        station, sim = self._station[1]
        X_pre, shape = poses[task.pose], shapes[task.pose]
        ctx = station.CreateDefaultContext()
        sim.reset_context(ctx)
        fix_station_inputs(station, ctx, X_WG_desired=X_pre, preshape=shape)
        sim.Initialize()
        sim.AdvanceTo(task.settle)
        X = station.info.tcp_frame.CalcPoseInWorld(station.plant().GetMyContextFromRoot(ctx))
        off, turn = pose_error(X, X_pre)
        return dict(rec, error_m=off, error_rad=turn)
