"""The whole visuo-haptic grasp (thesis §4.2, S1–S6) on the simulated ARMAR-6 station.

:class:`StationGrasping` builds one diagram::

    station ─► S1/S2 (AddTouchExploration: extractor, TouchSupervisor, ContactDetector,
               GpisEstimator) ─status, pose, estimate, contacts─► GraspSupervisor
    GraspSupervisor ─latched estimate─► GraspPlanner ─candidates─► GraspRating ─scores─►
    GraspSupervisor ─grasp pose, start─► CoordinatedGraspTrajectory ─pose, tendons─►
    GraspSupervisor ─X_WG_desired, finger/thumb commands─► station
    station ─wrist wrench, body poses, state─► GraspSupervisor

and :meth:`StationGrasping.run` simulates it from a fresh context until the supervisor is
DONE. The outcome is judged on the ground truth (:func:`judge_lift`), separately from the
supervisor's own verdict, which only uses the wrist F/T. Positions in W, m; times in s.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder

from vhdrake import objects
from vhdrake.control.grasp_trajectory import COORDINATED_KEY_POINTS, GraspKeyPoints
from vhdrake.grasping.candidates import DEFAULT_PLANNERS, GraspCandidate, PlannerParams
from vhdrake.grasping.rating import EpsilonRater, FootprintFirst, GraspRater
from vhdrake.perception.object_cloud import PerceptionParams
from vhdrake.station.build import MakeVhStation
from vhdrake.station.lift_judge import (
    PUSHED,
    SLIP_RISE,
    hand_touches_object,
    judge_lift,
    object_heights,
    object_position,
)
from vhdrake.station.scenario import Scenario
from vhdrake.station.touch_exploration import AddTouchExploration, prime_depth_hold
from vhdrake.surface.estimate import GpisEstimate, GpisParams
from vhdrake.systems.controllers.coordinated_grasp_trajectory import CoordinatedGraspTrajectory
from vhdrake.systems.planners.grasp_planner import AddGraspPlanner
from vhdrake.systems.planners.grasp_rating import AddGraspRating
from vhdrake.systems.supervisors.grasp_status import GraspMode, GraspStatus
from vhdrake.systems.supervisors.grasp_supervisor import GraspSupervisor
from vhdrake.systems.supervisors.grasp_supervisor_params import GraspSupervisorParams
from vhdrake.systems.supervisors.touch_status import TouchRecord
from vhdrake.systems.supervisors.touch_supervisor import TouchSupervisorParams


def set_grasp_object(scenario: Scenario, name: str) -> str:
    """Puts the object ``name`` into ``scenario`` (in place), resting: a robot-validation label
    (its library object, mass and dimensions, thesis Table 4.6), a primitive or YCB name (the
    library's mass and dimensions) or a mesh file (``.obj/.stl/.ply``, m). Collision geometry
    and, except for a label, the scale stay the scenario's. Returns the object's name; raises
    ValueError naming ``name``."""
    obj = scenario.object
    if name in objects.ROBOT_VALIDATION_SET:
        spec = objects.ROBOT_VALIDATION_SET[name]
        obj.name, obj.mass, obj.scale = spec.name, float(spec.mass or 0.0), float(spec.scale)
        obj.params = {k: list(np.atleast_1d(v)) for k, v in (spec.params or {}).items()}
        obj.resting = True
        return name
    if name.lower().endswith(objects.MESH_SUFFIXES) or "/" in name:
        path = Path(name).expanduser()
        if not path.is_file():
            raise ValueError(f"object {name!r}: mesh file not found")
        resolved = str(path.resolve())
    elif name.strip().lower() in objects.PRIMITIVES:
        resolved = name.strip().lower()
    else:
        try:
            resolved = objects.resolve_ycb_name(name)
        except ValueError as err:
            raise ValueError(
                f"object {name!r}: {err}; or a robot-validation label "
                f"({', '.join(objects.ROBOT_VALIDATION_SET)})"
            ) from None
    obj.name, obj.params, obj.mass, obj.resting = resolved, {}, 0.0, True
    return resolved


FAILURE_MODES = (
    "none",  # lifted
    "no grasp",  # the supervisor failed before grasping (no estimate, candidates or reach)
    "time out",  # max_time ran out
    "pushed",  # the object moved > PUSHED m before the closing started (approach collision)
    "slipped",  # it rose ≥ SLIP_RISE m with the hand but was not lifted in the end
    "not grasped",  # the hand closed and lifted without the object
)


def failure_mode(status: GraspStatus, lifted: bool, shift: float | None, rise: float) -> str:
    """Why a run did not lift its object (one of :data:`FAILURE_MODES`), from the supervisor's
    final status and the object's ground-truth motion: ``shift`` (m moved before the closing
    started, None when it never started) and ``rise`` (m, its highest rise)."""
    if lifted:
        return "none"
    if status.mode is not GraspMode.DONE:
        return "time out"
    if shift is None:
        return "no grasp"
    if shift > PUSHED:
        return "pushed"
    return "slipped" if rise >= SLIP_RISE else "not grasped"


@dataclass
class GraspRunResult:
    """Outcome of :meth:`StationGrasping.run`: the supervisor's final status (log, verdict,
    chosen candidate), the candidates and scores, the estimate, the contacts, the visual cloud
    the touches were planned from, the S2 approaches executed (a contact each, or None), the
    ground-truth judgement (``lifted``, ``outcome``, ``failure``: :func:`failure_mode`; how far
    the object was pushed before the closing started, m, None when no grasp started, and its
    highest rise, m), simulated time and wall time (s) per mode, and the total simulated
    time."""

    status: GraspStatus
    candidates: list[GraspCandidate]
    scores: np.ndarray
    estimate: GpisEstimate | None
    contacts: list
    visual: tuple[np.ndarray, np.ndarray] | None
    touches: tuple[TouchRecord, ...]
    lifted: bool
    outcome: str
    failure: str
    object_shift_m: float | None
    object_rise_m: float
    sim_time: float
    sim_s: dict[str, float] = field(default_factory=dict)
    wall_s: dict[str, float] = field(default_factory=dict)

    @property
    def chosen(self) -> GraspCandidate | None:
        i = self.status.chosen
        return None if i is None else self.candidates[i]


class StationGrasping:
    """The S1–S6 diagram for ``scenario`` (camera enabled): built once, run many times.

    ``rater``: the grasp rating (default the ε baseline); ``key_points``: the grasp
    trajectory (default the coordinated one; ``NAIVE_KEY_POINTS`` for the ablation);
    ``num_candidates``: S4's candidates (500, as on the robot); ``robust_pool``: S4 plans
    that many times as many and keeps the most robust on the estimate
    (``PlannerParams.robust_pool``, 1: off); ``priors``: the scene priors of
    ``bench_fusion --priors`` in S2 and the GPIS; ``footprint``: S4 also plans the footprint
    family (:mod:`vhdrake.grasping.footprint`) and the rating tries it first
    (:class:`~vhdrake.grasping.rating.FootprintFirst`); ``meshcat`` shows the station.
    """

    def __init__(
        self,
        scenario: Scenario,
        rater: GraspRater | None = None,
        key_points: GraspKeyPoints = COORDINATED_KEY_POINTS,
        num_candidates: int = 500,
        robust_pool: int = 1,
        params: GraspSupervisorParams | None = None,
        touch_params: TouchSupervisorParams | None = None,
        gpis: GpisParams | None = None,
        perception: PerceptionParams | None = None,
        priors: bool = False,
        footprint: bool = False,
        meshcat: Meshcat | None = None,
    ):
        builder = DiagramBuilder()
        station = builder.AddSystem(MakeVhStation(scenario, meshcat))
        station.set_name("station")
        top = scenario.table.top_height
        touch = AddTouchExploration(builder, station, touch_params, gpis, perception, priors=priors)
        planner = AddGraspPlanner(
            builder,
            PlannerParams(num_candidates=num_candidates, robust_pool=robust_pool),
            support_z=top,
            planners=DEFAULT_PLANNERS + ("footprint",) if footprint else DEFAULT_PLANNERS,
        )
        if footprint:
            rater = FootprintFirst(rater if rater is not None else EpsilonRater())
        rating = AddGraspRating(builder, rater)
        trajectory = builder.AddSystem(CoordinatedGraspTrajectory(key_points))
        trajectory.set_name("grasp_trajectory")
        sup = builder.AddSystem(
            GraspSupervisor(
                station.plant(),
                touch.supervisor.reach,
                params,
                key_points,
            )
        )
        sup.set_name("grasp_supervisor")
        c = builder.Connect
        i, o = sup.GetInputPort, sup.GetOutputPort
        c(touch.supervisor.status_output_port(), i("touch_status"))
        c(touch.supervisor.X_WG_desired_output_port(), i("touch_X_WG"))
        c(touch.estimator.estimate_output_port(), i("estimate"))
        c(touch.detector.contacts_output_port(), i("contacts"))
        c(o("estimate_to_plan"), planner.estimate_input_port())
        c(o("estimate_to_plan"), rating.estimate_input_port())
        c(planner.candidates_output_port(), rating.candidates_input_port())
        c(planner.candidates_output_port(), i("candidates"))
        c(planner.status_output_port(), i("planner_status"))
        c(rating.scores_output_port(), i("scores"))
        c(o("X_WG_grasp"), trajectory.GetInputPort("X_WG_grasp"))
        c(o("grasp_start"), trajectory.GetInputPort("start"))
        c(o("grasp_preshape"), trajectory.GetInputPort("preshape"))
        c(o("grasp_pitch_scale"), trajectory.GetInputPort("pitch_scale"))
        for name in ("X_WG", "finger", "thumb"):
            port = "X_WG_desired" if name == "X_WG" else f"{name}_command"
            c(trajectory.GetOutputPort(port), i(f"trajectory_{name}"))
        c(trajectory.GetOutputPort("done"), i("trajectory_done"))
        c(station.GetOutputPort("wrist_ft.wrench"), i("wrench"))
        c(station.GetOutputPort("hand.tendon_state"), i("hand_tendon_state"))
        c(station.GetOutputPort("plant.body_poses"), i("body_poses"))
        c(station.GetOutputPort("plant.state"), i("plant_state"))
        c(o("X_WG_desired"), station.GetInputPort("arm.X_WG_desired"))
        c(o("finger_command"), station.GetInputPort("hand.finger_command"))
        c(o("thumb_command"), station.GetInputPort("hand.thumb_command"))
        self.diagram = builder.Build()
        self.diagram.set_name("station_grasp")
        self.station, self.touch, self.planner, self.rating = station, touch, planner, rating
        self.trajectory, self.supervisor, self.scenario = trajectory, sup, scenario
        self.key_points = key_points
        self.simulator = Simulator(self.diagram)
        ApplySimulatorConfig(scenario.simulator_config, self.simulator)

    def run(
        self,
        num_touches: int = 1,
        max_time: float = 120.0,
        realtime_rate: float = 0.0,
        monitor=None,
        seed: int | None = None,
        X_WO: RigidTransform | None = None,
    ) -> GraspRunResult:
        """Looks, touches ``num_touches`` times, fuses, plans, rates and grasps until the
        supervisor is DONE or ``max_time`` (s, simulated) runs out. ``monitor(context,
        status)`` is called every 0.1 s of simulated time. ``seed`` seeds the sensor noise,
        the touch planner and the grasp planner for this run (default: the scenario's);
        ``X_WO`` places the object for this run (default: the scenario's placement)."""
        if not (np.isfinite(max_time) and max_time > 0):
            raise ValueError(f"max_time: expected a positive time in s, got {max_time!r}")
        if not (isinstance(num_touches, int | np.integer) and num_touches >= 0):
            raise ValueError(f"num_touches: expected an integer ≥ 0, got {num_touches!r}")
        context = self.diagram.CreateDefaultContext()
        touch = self.touch.supervisor
        touch.set_num_touches(touch.GetMyMutableContextFromRoot(context), int(num_touches))
        if seed is not None:
            self.station.set_noise_seed(self.station.GetMyMutableContextFromRoot(context), seed)
            touch.set_seed(touch.GetMyMutableContextFromRoot(context), seed)
            self.planner.set_seed(self.planner.GetMyMutableContextFromRoot(context), seed)
        if X_WO is not None:
            plant = self.station.plant()
            plant.SetFreeBodyPose(
                plant.GetMyMutableContextFromRoot(context), self.station.info.object_body, X_WO
            )
        prime_depth_hold(self.station, context)
        self.simulator.reset_context(context)
        self.simulator.set_target_realtime_rate(realtime_rate)
        self.simulator.Initialize()
        port = self.supervisor.status_output_port()
        sup_ctx = self.supervisor.GetMyContextFromRoot(context)
        wall: dict[str, float] = {}
        t, hold_start = 0.0, None
        p0, shift, rise = object_position(self.station, context), None, 0.0
        while t < max_time:
            status: GraspStatus = port.Eval(sup_ctx)
            if status.mode is GraspMode.DONE:
                break
            if status.mode is GraspMode.HOLD and hold_start is None:
                hold_start = object_heights(self.station, context)
            p = object_position(self.station, context)
            if status.mode is GraspMode.GRASP and shift is None:  # pushed before the closing?
                shift = float(np.linalg.norm(p - p0))
            rise = max(rise, float(p[2] - p0[2]))
            w0 = time.perf_counter()
            t = min(t + 0.1, max_time)
            self.simulator.AdvanceTo(t)
            key = status.mode.value
            wall[key] = wall.get(key, 0.0) + time.perf_counter() - w0
            if monitor is not None:
                monitor(context, port.Eval(sup_ctx))
        status = port.Eval(sup_ctx)
        lowest, gap = object_heights(self.station, context)
        sink = 0.0 if hold_start is None else max(0.0, hold_start[1] - gap)
        lifted, outcome = judge_lift(lowest, sink, hand_touches_object(self.station, context))
        if status.mode is not GraspMode.DONE:
            outcome = f"time out at {t:.1f} s in {status.mode.value}"
            lifted = False
        failure = failure_mode(status, lifted, shift, rise)
        rating_ctx = self.rating.GetMyContextFromRoot(context)
        planner_ctx = self.planner.GetMyContextFromRoot(context)
        est_ctx = self.touch.estimator.GetMyContextFromRoot(context)
        touch_status = touch.status_output_port().Eval(touch.GetMyContextFromRoot(context))
        return GraspRunResult(
            status=status,
            candidates=list(self.planner.candidates_output_port().Eval(planner_ctx)),
            scores=np.asarray(self.rating.scores_output_port().Eval(rating_ctx)),
            estimate=status.estimate or self.touch.estimator.current_estimate(est_ctx),
            contacts=list(
                self.touch.detector.contacts_output_port().Eval(
                    self.touch.detector.GetMyContextFromRoot(context)
                )
            ),
            visual=touch_status.visual,
            touches=tuple(touch_status.touches),
            lifted=lifted,
            outcome=outcome,
            failure=failure,
            object_shift_m=shift,
            object_rise_m=rise,
            sim_time=t,
            sim_s={m.value: d for m, d in status.durations(t).items()},
            wall_s=wall,
        )
