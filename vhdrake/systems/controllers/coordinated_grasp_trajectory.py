"""CoordinatedGraspTrajectory: plays a grasp trajectory (fingers, thumb, wrist, lift) of
:mod:`vhdrake.control.grasp_trajectory` from a start trigger."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import Context, EventStatus, LeafSystem, State

from vhdrake.control.grasp_trajectory import (
    GraspKeyPoints,
    GraspTrajectorySample,
    grasp_trajectory_at,
)


@dataclass(frozen=True)
class _Latch:
    """Start time (s), the grasp pose and the key points (pre-shape and pitch scale applied)
    latched with it; None before the start."""

    t_start: float | None = None
    X_WG: RigidTransform | None = None
    key_points: GraspKeyPoints | None = None


class CoordinatedGraspTrajectory(LeafSystem):
    """The grasp trajectory of ``key_points`` (default :meth:`GraspKeyPoints.coordinated`),
    started once by a trigger.

    Input ports:
        X_WG_grasp: ``RigidTransform``, the selected grasp pose of the ``right_tcp`` frame in W.
        start: vector(1); the trajectory starts at the first update (every ``period`` s) at
            which it is > 0.5; the start time and ``X_WG_grasp`` are latched then (later
            changes of the inputs are ignored).
        preshape: vector(2), optional: the candidate's pre-shape (finger, thumb) tendon
            fractions in [0, 1], a lower bound on the commands
            (:meth:`GraspKeyPoints.with_preshape`); latched with the start. Unconnected: the
            key points as given.
        pitch_scale: vector(1), optional: the fraction in [0, 1] of the key points' wrist
            pitch to run (:meth:`GraspKeyPoints.with_pitch_scale`; the supervisor lowers it
            where the arm cannot reach the fully pitched start); latched with the start.
            Unconnected: the full pitch.
    Output ports:
        X_WG_desired: ``RigidTransform``, commanded ``right_tcp`` pose in W. Before the start:
            the trajectory at t = 0 for the current ``X_WG_grasp`` (backed off and pitched
            back from it).
        finger_command: vector(1), finger tendon command, 0 (open) – 1 (closed).
        thumb_command: vector(1), thumb tendon command, 0 (open) – 1 (closed).
        done: vector(1), 1 from ``start + key_points.lift_end`` on (the lift has ended),
            else 0.
    State:
        one abstract latch (start time in s, grasp pose, key points with the pre-shape and
        the pitch scale).
    """

    def __init__(self, key_points: GraspKeyPoints | None = None, period: float = 0.01):
        super().__init__()
        if not (np.isfinite(period) and period > 0):
            raise ValueError(f"period: expected a positive period in s, got {period!r}")
        if key_points is not None and not isinstance(key_points, GraspKeyPoints):
            raise ValueError(f"key_points: expected GraspKeyPoints, got {type(key_points)}")
        self._kp = key_points or GraspKeyPoints.coordinated()
        self._grasp_port = self.DeclareAbstractInputPort(
            "X_WG_grasp", AbstractValue.Make(RigidTransform())
        )
        self._start_port = self.DeclareVectorInputPort("start", 1)
        self._preshape_port = self.DeclareVectorInputPort("preshape", 2)
        self._pitch_port = self.DeclareVectorInputPort("pitch_scale", 1)
        self._latch = self.DeclareAbstractState(AbstractValue.Make(_Latch()))
        ticket = {
            self.abstract_state_ticket(self._latch),
            self.time_ticket(),
            self.input_port_ticket(self._grasp_port.get_index()),
            self.input_port_ticket(self._preshape_port.get_index()),
            self.input_port_ticket(self._pitch_port.get_index()),
        }
        self._X_port = self.DeclareAbstractOutputPort(
            "X_WG_desired",
            lambda: AbstractValue.Make(RigidTransform()),
            lambda ctx, out: out.set_value(self.sample(ctx).X_WD),
            prerequisites_of_calc=ticket,
        )
        self._finger_port = self.DeclareVectorOutputPort(
            "finger_command",
            1,
            lambda ctx, out: out.SetFromVector([self.sample(ctx).finger_command]),
            prerequisites_of_calc=ticket,
        )
        self._thumb_port = self.DeclareVectorOutputPort(
            "thumb_command",
            1,
            lambda ctx, out: out.SetFromVector([self.sample(ctx).thumb_command]),
            prerequisites_of_calc=ticket,
        )
        self._done_port = self.DeclareVectorOutputPort(
            "done",
            1,
            lambda ctx, out: out.SetFromVector([1.0 if self.is_done(ctx) else 0.0]),
            prerequisites_of_calc={self.abstract_state_ticket(self._latch), self.time_ticket()},
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)

    # Accessors.
    def X_WG_grasp_input_port(self):
        return self._grasp_port

    def start_input_port(self):
        return self._start_port

    def preshape_input_port(self):
        return self._preshape_port

    def pitch_scale_input_port(self):
        return self._pitch_port

    def X_WG_desired_output_port(self):
        return self._X_port

    def finger_command_output_port(self):
        return self._finger_port

    def thumb_command_output_port(self):
        return self._thumb_port

    def done_output_port(self):
        return self._done_port

    @property
    def key_points(self) -> GraspKeyPoints:
        return self._kp

    def start_time(self, context: Context) -> float | None:
        """s, the latched start time in this system's ``context``; None before the start."""
        return context.get_abstract_state(self._latch).get_value().t_start

    def sample(self, context: Context) -> GraspTrajectorySample:
        """The trajectory now (this system's ``context``): before the start at t = 0 for the
        current ``X_WG_grasp``, then at ``time − start`` for the latched grasp pose."""
        latch = context.get_abstract_state(self._latch).get_value()
        if latch.t_start is None:
            kp = self._current_key_points(context)
            return grasp_trajectory_at(kp, self._grasp_port.Eval(context), 0.0)
        return grasp_trajectory_at(latch.key_points, latch.X_WG, context.get_time() - latch.t_start)

    def _current_key_points(self, context: Context) -> GraspKeyPoints:
        kp = self._kp
        if self._pitch_port.HasValue(context):
            kp = kp.with_pitch_scale(float(self._pitch_port.Eval(context)[0]))
        if self._preshape_port.HasValue(context):
            kp = kp.with_preshape(self._preshape_port.Eval(context))
        return kp

    def is_done(self, context: Context) -> bool:
        """True once the lift has ended (this system's ``context``)."""
        t0 = self.start_time(context)
        return t0 is not None and context.get_time() - t0 >= self._kp.lift_end

    def _update(self, context: Context, state: State) -> EventStatus:
        if self.start_time(context) is not None or self._start_port.Eval(context)[0] <= 0.5:
            return EventStatus.DidNothing()
        X_WG = RigidTransform(self._grasp_port.Eval(context))  # a copy
        kp = self._current_key_points(context)
        latch = _Latch(t_start=context.get_time(), X_WG=X_WG, key_points=kp)
        state.get_mutable_abstract_state(self._latch).set_value(latch)
        return EventStatus.Succeeded()
