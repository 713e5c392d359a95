"""One given grasp executed on the station with physics: start pose, close, lift, hold.

:class:`GraspExecution` builds one diagram::

    grasp pose, pre-shape, start (exported inputs) ─► CoordinatedGraspTrajectory
        ─X_WG_desired, finger/thumb commands─► station (ARMAR-6, table, object)

and :meth:`GraspExecution.run` executes one grasp pose from a fresh context: the arm starts at
the trajectory's start pose (its joints set by IK: no transit, no perception), the hand takes
the candidate's pre-shape there for ``preshape_time`` s, then the trajectory plays (the
coordinated close of thesis Fig 4.20, or the naive one), lifts and holds. The outcome is
judged on the ground truth as in the whole pipeline
(:func:`~vhdrake.station.lift_judge.judge_lift`).
This is what a grasp label is compared with (``apps/bench_label_validity.py``): the physics
of the hand closing on the object, without the perception and transit of the full pipeline.
Poses in W, lengths in m, times in s.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder

from vhdrake.control.grasp_trajectory import (
    COORDINATED_KEY_POINTS,
    GraspKeyPoints,
    grasp_trajectory_at,
)
from vhdrake.control.reach import RightArmReach
from vhdrake.robot import armar6 as A
from vhdrake.robot.fingertips import middle_fingertip
from vhdrake.station.build import MakeVhStation
from vhdrake.station.lift_judge import (
    PUSHED,
    SLIP_RISE,
    hand_object_contacts,
    hand_touches_object,
    judge_lift,
    object_heights,
    object_position,
)
from vhdrake.station.scenario import Scenario
from vhdrake.systems.controllers.coordinated_grasp_trajectory import CoordinatedGraspTrajectory

EXECUTION_FAILURES = (
    "none",  # lifted
    "unreachable",  # no IK solution for the start or the grasp pose
    "pushed",  # the object moved > PUSHED m before the hand was commanded closed
    "toppled",  # it tilted > TOPPLED rad before the lift and was not lifted
    "slipped",  # it rose ≥ SLIP_RISE m with the hand but was not lifted in the end
    "not grasped",  # the hand closed and lifted without the object
    "diverged",  # the simulation's state became non-finite (thin objects, stiff contact)
    "sim error",  # Drake stopped the simulation with an error (e.g. a degenerate contact patch)
)
TOPPLED = np.radians(30.0)  # rad


@dataclass(frozen=True)
class ExecutionResult:
    """Outcome of one executed grasp: ``lifted`` and ``outcome`` (:func:`judge_lift`),
    ``failure`` (one of :data:`EXECUTION_FAILURES`), how far the object moved before the hand
    was commanded closed (``shift_before_close_m``) and while it closed (``shift_closing_m``),
    its tilt before the lift (rad), highest rise (m), the TCP's distance from the grasp pose
    when the hand was closed (m), the hand links touching the object then (``contacts``: link
    named as the planning hand's slots → contact force, N;
    :func:`~vhdrake.station.lift_judge.hand_object_contacts`), simulated and wall time (s)."""

    lifted: bool
    outcome: str
    failure: str
    shift_before_close_m: float
    shift_closing_m: float
    tilt_rad: float
    rise_m: float
    reach_error_m: float
    contacts: dict[str, float]
    sim_time: float
    wall_s: float

    def to_dict(self) -> dict:
        return {k: (bool(v) if k == "lifted" else v) for k, v in self.__dict__.items()}


class SimulationFailed(RuntimeError):
    """The simulation stopped between ``time`` and ``time`` + 0.1 s: its state became non-finite
    (``failure`` "diverged") or Drake raised an error ("sim error", its message in ``reason``)."""

    def __init__(self, time: float, failure: str, reason: str = ""):
        what = "diverged" if failure == "diverged" else f"failed ({reason})"
        super().__init__(f"the simulation {what} after t = {time:.2f} s")
        self.time, self.failure = float(time), failure


def _not_executed(outcome: str, failure: str, sim_time: float, t_wall: float) -> ExecutionResult:
    """The result of a grasp that was not (completely) executed."""
    return ExecutionResult(
        lifted=False,
        outcome=outcome,
        failure=failure,
        shift_before_close_m=0.0,
        shift_closing_m=0.0,
        tilt_rad=0.0,
        rise_m=0.0,
        reach_error_m=float("nan"),
        contacts={},
        sim_time=float(sim_time),
        wall_s=time.perf_counter() - t_wall,
    )


def _tilt(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle (rad) between the object's z axes of two orientations."""
    return float(np.arccos(np.clip(R_a[:, 2] @ R_b[:, 2], -1.0, 1.0)))


class GraspExecution:
    """The station with a grasp trajectory for ``scenario`` (camera off): built once, run
    for many grasp poses. ``key_points``: the trajectory (coordinated by default);
    ``preshape_time``: s the hand takes its pre-shape at the start pose; ``hold_time``: s
    held after the lift before the verdict."""

    def __init__(
        self,
        scenario: Scenario,
        key_points: GraspKeyPoints = COORDINATED_KEY_POINTS,
        preshape_time: float = 0.5,
        hold_time: float = 1.0,
    ):
        for name, v in (("preshape_time", preshape_time), ("hold_time", hold_time)):
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: expected a time ≥ 0 s, got {v!r}")
        scenario.camera.enabled = False
        builder = DiagramBuilder()
        station = builder.AddSystem(MakeVhStation(scenario))
        station.set_name("station")
        trajectory = builder.AddSystem(CoordinatedGraspTrajectory(key_points))
        trajectory.set_name("grasp_trajectory")
        c = builder.Connect
        c(trajectory.X_WG_desired_output_port(), station.GetInputPort("arm.X_WG_desired"))
        c(trajectory.finger_command_output_port(), station.GetInputPort("hand.finger_command"))
        c(trajectory.thumb_command_output_port(), station.GetInputPort("hand.thumb_command"))
        exported = [
            builder.ExportInput(trajectory.X_WG_grasp_input_port(), "X_WG_grasp"),
            builder.ExportInput(trajectory.preshape_input_port(), "preshape"),
            builder.ExportInput(trajectory.start_input_port(), "start"),
        ]
        self.diagram = builder.Build()
        self._X_port, self._pre_port, self._start_port = (
            self.diagram.get_input_port(i) for i in exported
        )
        self.station, self.trajectory, self.scenario = station, trajectory, scenario
        self.key_points = key_points
        self.preshape_time, self.hold_time = float(preshape_time), float(hold_time)
        plant = station.plant()
        self.reach = RightArmReach(
            scenario.robot,
            middle_fingertip(plant, station.scene_graph()),
            table_z=scenario.table.top_height,
        )
        self._arm_joints = [plant.GetJointByName(n) for n in A.arm_joint_names("right")]
        self._controller = station.GetSubsystemByName("arm_controller")
        self.simulator = Simulator(self.diagram)
        ApplySimulatorConfig(scenario.simulator_config, self.simulator)

    def start_pose(self, X_WG) -> RigidTransform:
        """The trajectory's start pose (backed off and pitched back) for the grasp ``X_WG``."""
        return grasp_trajectory_at(self.key_points, X_WG, 0.0).X_WD

    def arm_positions(self, X_WG) -> np.ndarray | None:
        """Right-arm joint positions (8,) at the start pose of ``X_WG`` from which IK also
        reaches ``X_WG`` itself; None when either is out of reach."""
        X = X_WG if isinstance(X_WG, RigidTransform) else RigidTransform(np.asarray(X_WG))
        q_start = self.reach.solve_tcp(self.start_pose(X))
        if q_start is None or self.reach.solve_tcp(X, q_start) is None:
            return None
        return q_start

    def run(
        self, X_WG, preshape=(0.0, 0.0), X_WO: RigidTransform | None = None, q_arm=None
    ) -> ExecutionResult:
        """Executes the grasp ``X_WG`` (TCP pose in W, 4x4 or RigidTransform) with the
        pre-shape ``preshape`` (finger, thumb tendon fractions), the object at ``X_WO``
        (default the scenario's placement). ``q_arm``: the arm's start positions (8,),
        default :meth:`arm_positions`; an unreachable grasp returns failure
        ``"unreachable"`` without simulating."""
        t_wall = time.perf_counter()
        X = X_WG if isinstance(X_WG, RigidTransform) else RigidTransform(np.asarray(X_WG))
        if q_arm is None:
            q_arm = self.arm_positions(X)
        if q_arm is None:
            outcome = "start or grasp pose out of the arm's reach"
            return _not_executed(outcome, "unreachable", 0.0, t_wall)
        try:
            return self._simulate(X, preshape, X_WO, q_arm, t_wall)
        except SimulationFailed as err:
            return _not_executed(str(err), err.failure, err.time, t_wall)

    def _simulate(self, X: RigidTransform, preshape, X_WO, q_arm, t_wall: float):
        context = self.diagram.CreateDefaultContext()
        station, plant = self.station, self.station.plant()
        pctx = plant.GetMyMutableContextFromRoot(context)
        if X_WO is not None:
            plant.SetFreeBodyPose(pctx, station.info.object_body, X_WO)
        for joint, q in zip(self._arm_joints, np.asarray(q_arm, dtype=float), strict=True):
            joint.set_angle(pctx, float(q))
        kin = self._controller.kinematics
        q_ctrl = plant.GetPositions(pctx)[kin.q_indices]
        self._controller.set_initial_command(
            self._controller.GetMyMutableContextFromRoot(context), q_ctrl
        )
        self._X_port.FixValue(context, AbstractValue.Make(X))
        self._pre_port.FixValue(context, np.asarray(preshape, dtype=float).reshape(2))
        self._start_port.FixValue(context, [0.0])
        sim = self.simulator
        sim.reset_context(context)
        sim.Initialize()
        X_WO0 = plant.EvalBodyPoseInWorld(pctx, station.info.object_body).GetAsMatrix4()
        p0, rise = X_WO0[:3, 3].copy(), 0.0

        def advance(t_end):
            nonlocal rise
            while (t := sim.get_context().get_time()) < t_end - 1e-9:
                try:
                    sim.AdvanceTo(min(t + 0.1, t_end))
                except (RuntimeError, SystemExit) as err:  # pydrake raises either from a calc
                    if not np.all(np.isfinite(plant.GetPositions(pctx))):
                        raise SimulationFailed(t, "diverged") from err
                    raise SimulationFailed(t, "sim error", str(err).splitlines()[0]) from err
                rise = max(rise, float(object_position(station, context)[2] - p0[2]))

        advance(self.preshape_time)
        self._start_port.FixValue(context, [1.0])
        kp = self.key_points
        advance(self.preshape_time + 0.05)  # the trajectory latches its start at an update
        t0 = self.trajectory.start_time(self.trajectory.GetMyContextFromRoot(context))
        # The hand is commanded closed at the second-to-last key point's end.
        t_close = t0 + kp.times[-2] if kp.num_key_points > 1 else t0
        advance(t_close)
        shift_before = float(np.linalg.norm(object_position(station, context) - p0))
        p_close = object_position(station, context)
        advance(t0 + kp.closing_end)
        shift_closing = float(np.linalg.norm(object_position(station, context) - p_close))
        X_tcp = station.info.tcp_frame.CalcPoseInWorld(pctx)
        reach_error = float(np.linalg.norm(X_tcp.translation() - X.translation()))
        contacts = hand_object_contacts(station, context)
        R_O = plant.EvalBodyPoseInWorld(pctx, station.info.object_body).rotation().matrix()
        tilt = _tilt(X_WO0[:3, :3], R_O)
        advance(t0 + kp.lift_end)
        _, gap0 = object_heights(station, context)
        advance(t0 + kp.lift_end + self.hold_time)
        lowest, gap = object_heights(station, context)
        lifted, outcome = judge_lift(
            lowest, max(0.0, gap0 - gap), hand_touches_object(station, context)
        )
        if lifted:
            failure = "none"
        elif shift_before > PUSHED:
            failure = "pushed"
        elif tilt > TOPPLED:
            failure = "toppled"
        else:
            failure = "slipped" if rise >= SLIP_RISE else "not grasped"
        return ExecutionResult(
            lifted=lifted,
            outcome=outcome,
            failure=failure,
            shift_before_close_m=shift_before,
            shift_closing_m=shift_closing,
            tilt_rad=tilt,
            rise_m=rise,
            reach_error_m=reach_error,
            contacts=contacts,
            sim_time=float(sim.get_context().get_time()),
            wall_s=time.perf_counter() - t_wall,
        )
