"""GraspSupervisor: the visuo-haptic grasp (thesis §4.2, S1–S6) sequenced on the station.

Modes (:class:`~vhdrake.systems.supervisors.grasp_status.GraspMode`), in order:

* LOOK, TOUCH — the :class:`~vhdrake.systems.supervisors.touch_supervisor.TouchSupervisor`'s
  S1 cloud and S2 touches; this system waits for it and forwards its arm command.
* FUSE — latch the GPIS once it includes every contact; offer it to the ``GraspPlanner``.
* PLAN (S4), RATE (S5) — the planner's candidates, the ``GraspRating`` scores.
* FILTER — the top grasps (``top_only``, as on the robot, §4.5.6; ``min_tilt`` drops those
  near straight down) by decreasing score: the first whose pre-grasp, trajectory start and
  grasp poses the right arm reaches (IK within joint limits; IK only until one passes) at
  the first of ``pitch_scales`` that does (:mod:`vhdrake.control.grasp_start`).
* APPROACH — up, across and down to the pre-grasp pose (``pregrasp_distance`` behind the
  trajectory's start pose), holding the candidate's pre-shape.
* DESCEND — along the approach (``descend_speed``, starting and stopping at ``descend_accel``)
  until the wrist F/T feels contact (‖F − F0‖ > ΔF, eq 4.8, F0
  taken at the pre-grasp) or the start pose is reached; a contact moves the grasp back by
  the distance not travelled. With ``descend_to_contact`` the descent goes on through the
  grasp pose until contact (at most that far beyond it), and the grasp pose becomes the pose
  where the open hand felt it (the planner's grasp pose is where the open hand touches the
  estimate; the touch corrects it along the approach). A footprint grasp ignores the F/T
  here: its open thumb lands on the object's top by design (:mod:`vhdrake.grasping.footprint`).
* GRASP, LIFT (S6) — the :class:`~vhdrake.systems.controllers.coordinated_grasp_trajectory.
  CoordinatedGraspTrajectory`, with the pre-shape as the lower bound of its tendon commands.
* HOLD — keep still for ``hold_time``, weigh the object with the wrist F/T (the force's gain
  over the open hand) and feel whether the hand closed on something (its tendon closures):
  :meth:`GraspSupervisorParams.hold_verdict`; then DONE.

A candidate the arm does not reach in time is given up and FILTER goes on with the next;
every mode has a timeout; every transition is logged (:class:`GraspStatus.log`, and at INFO
to this module's logger: simulated time, mode entered, note). The
planning and geometry live in plain modules (``control.reach``, ``grasping``); this
LeafSystem only sequences. All in W, m, s, N.
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context, EventStatus, LeafSystem, State

from vhdrake.control.grasp_start import reachable_grasp_start
from vhdrake.control.grasp_trajectory import COORDINATED_KEY_POINTS, GraspKeyPoints
from vhdrake.control.motion_profile import trapezoid_duration, trapezoid_travel
from vhdrake.control.reach import (
    RightArmReach,
    backed_off,
    pose_error,
    pose_reached,
    safe_waypoints,
)
from vhdrake.grasping.candidates import GraspCandidate
from vhdrake.grasping.rating import best_candidates
from vhdrake.robot import armar6 as A
from vhdrake.surface.estimate import GpisEstimate
from vhdrake.systems.supervisors.grasp_status import GraspMode, GraspStatus, ModeChange
from vhdrake.systems.supervisors.grasp_supervisor_params import GraspSupervisorParams
from vhdrake.systems.supervisors.touch_status import SupervisorStatus

logger = logging.getLogger(__name__)

M = GraspMode


class GraspSupervisor(LeafSystem):
    """Sequences one grasp of the right hand on the station (see the module docstring).

    Input ports:
        touch_status: :class:`SupervisorStatus` of the TouchSupervisor (S1, S2).
        touch_X_WG: ``RigidTransform``, the TouchSupervisor's commanded TCP pose.
        estimate: ``GpisEstimate`` (GpisEstimator).
        contacts: ``list[Contact]`` (ContactDetector), to check the estimate has them all.
        candidates: ``list[GraspCandidate]`` (GraspPlanner, planned on ``estimate_to_plan``).
        planner_status: ``str`` (GraspPlanner).
        scores: ``np.ndarray`` (N,) (GraspRating).
        trajectory_X_WG: ``RigidTransform``; trajectory_finger, trajectory_thumb: vector(1);
            trajectory_done: vector(1) (CoordinatedGraspTrajectory).
        wrench: 6-vector [f; τ], N, N·m, sensor frame (the station's ``wrist_ft.wrench``).
        hand_tendon_state: vector(4), optional (``hand.tendon_state``), recorded after HOLD.
        body_poses: the plant's body poses; plant_state: the plant's [q; v].
    Output ports:
        X_WG_desired: ``RigidTransform``, commanded right TCP pose in W (to the station).
        finger_command, thumb_command: vector(1), tendon commands 0 open … 1 closed.
        estimate_to_plan: ``GpisEstimate``, empty until FUSE latches one (to the planner and
            the rating).
        X_WG_grasp: ``RigidTransform``, the chosen grasp's TCP pose (to the trajectory).
        grasp_preshape: vector(2), its pre-shape (finger, thumb tendon fractions; 0 before
            one is chosen), held during the approach and a lower bound of the trajectory's
            commands.
        grasp_pitch_scale: vector(1), the fraction of the trajectory's wrist pitch the
            chosen grasp starts with (1 before one is chosen; to the trajectory).
        grasp_start: vector(1), 1 from GRASP on (the trajectory's ``start``).
        status: :class:`GraspStatus`.
    State: one abstract :class:`GraspStatus`; a periodic unrestricted update every
    ``period`` s advances the mode (IK runs inside it).

    ``key_points``: the grasp trajectory the CoordinatedGraspTrajectory runs (its start
    pose, behind and pitched from the grasp pose, is where the descent ends); ``reach``: the
    right arm's IK (the TouchSupervisor's).
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        reach: RightArmReach,
        params: GraspSupervisorParams | None = None,
        key_points: GraspKeyPoints = COORDINATED_KEY_POINTS,
        period: float = 0.01,
    ):
        super().__init__()
        if not (np.isfinite(period) and period > 0):
            raise ValueError(f"period: expected a positive period in s, got {period}")
        self._params = params or GraspSupervisorParams()
        self._reach, self._key_points = reach, key_points
        self._duration = key_points.duration
        tcp = plant.GetFrameByName("right_tcp")
        self._tcp_body, self._X_BG = int(tcp.body().index()), tcp.GetFixedPoseInBodyFrame()
        robot = tcp.model_instance()
        self._arm_q = np.array(A.joint_position_indices(plant, robot, A.arm_joint_names("right")))
        self._X_WG0 = tcp.CalcPoseInWorld(plant.CreateDefaultContext())

        port = self.DeclareAbstractInputPort
        self._touch_status = port("touch_status", AbstractValue.Make(SupervisorStatus()))
        self._touch_X = port("touch_X_WG", AbstractValue.Make(RigidTransform()))
        self._estimate = port("estimate", AbstractValue.Make(GpisEstimate()))
        self._contacts = port("contacts", AbstractValue.Make([]))
        self._candidates = port("candidates", AbstractValue.Make([]))
        self._planner_status = port("planner_status", AbstractValue.Make(""))
        self._scores = port("scores", AbstractValue.Make(np.zeros(0)))
        self._traj_X = port("trajectory_X_WG", AbstractValue.Make(RigidTransform()))
        self._traj_finger = self.DeclareVectorInputPort("trajectory_finger", 1)
        self._traj_thumb = self.DeclareVectorInputPort("trajectory_thumb", 1)
        self._traj_done = self.DeclareVectorInputPort("trajectory_done", 1)
        self._wrench = self.DeclareVectorInputPort("wrench", 6)
        self._tendons = self.DeclareVectorInputPort("hand_tendon_state", 4)
        self._poses = port("body_poses", AbstractValue.Make([RigidTransform()]))
        self._plant_state = self.DeclareVectorInputPort(
            "plant_state", plant.num_positions() + plant.num_velocities()
        )

        self._state = self.DeclareAbstractState(AbstractValue.Make(GraspStatus()))
        st = {self.abstract_state_ticket(self._state)}
        ticket = st | {self.time_ticket(), self.all_input_ports_ticket()}
        self._X_port = self.DeclareAbstractOutputPort(
            "X_WG_desired",
            lambda: AbstractValue.Make(RigidTransform()),
            self._calc_X,
            prerequisites_of_calc=ticket,
        )
        self._finger_port = self.DeclareVectorOutputPort(
            "finger_command", 1, lambda c, o: o.SetFromVector([self._hand(c)[0]]), ticket
        )
        self._thumb_port = self.DeclareVectorOutputPort(
            "thumb_command", 1, lambda c, o: o.SetFromVector([self._hand(c)[1]]), ticket
        )
        self._estimate_port = self.DeclareAbstractOutputPort(
            "estimate_to_plan",
            lambda: AbstractValue.Make(GpisEstimate()),
            lambda c, o: o.set_value(self._status(c).estimate or _EMPTY),
            prerequisites_of_calc=st,
        )
        self._grasp_port = self.DeclareAbstractOutputPort(
            "X_WG_grasp",
            lambda: AbstractValue.Make(RigidTransform()),
            lambda c, o: o.set_value(self._status(c).X_grasp or self._X_WG0),
            prerequisites_of_calc=st,
        )
        self._preshape_port = self.DeclareVectorOutputPort(
            "grasp_preshape",
            2,
            lambda c, o: o.SetFromVector(self._preshape(c, self._status(c))),
            prerequisites_of_calc=st | {self._candidates.ticket()},
        )
        self.DeclareVectorOutputPort(
            "grasp_pitch_scale",
            1,
            lambda c, o: o.SetFromVector([self._status(c).pitch_scale]),
            prerequisites_of_calc=st,
        )
        self._start_port = self.DeclareVectorOutputPort(
            "grasp_start",
            1,
            lambda c, o: o.SetFromVector([1.0 if self._grasping(self._status(c)) else 0.0]),
            prerequisites_of_calc=st,
        )
        self._status_port = self.DeclareAbstractOutputPort(
            "status",
            lambda: AbstractValue.Make(GraspStatus()),
            lambda c, o: o.set_value(self._status(c)),
            prerequisites_of_calc=st,
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)

    # Accessors (the other ports by name: ``GetInputPort("scores")``, …).
    def status_output_port(self):
        return self._status_port

    def X_WG_desired_output_port(self):
        return self._X_port

    @property
    def params(self) -> GraspSupervisorParams:
        return self._params

    # Sequencing.
    def _status(self, context: Context) -> GraspStatus:
        return context.get_abstract_state(self._state).get_value()

    @staticmethod
    def _grasping(s: GraspStatus) -> bool:
        return s.mode in (M.GRASP, M.LIFT, M.HOLD) or (s.mode is M.DONE and s.weight_N is not None)

    def _tcp_pose(self, context: Context) -> RigidTransform:
        return self._poses.Eval(context)[self._tcp_body].multiply(self._X_BG)

    def _update(self, context: Context, state: State) -> EventStatus:
        s = self._status(context)
        new = getattr(self, f"_on_{s.mode.value}")(context, s)
        if new is s:
            return EventStatus.DidNothing()
        for change in new.log[len(s.log) :]:  # the transitions this update recorded
            note = f": {change.note}" if change.note else ""
            logger.info("%.2f s: grasp %s%s", change.time, change.entered.value.upper(), note)
        state.get_mutable_abstract_state(self._state).set_value(new)
        return EventStatus.Succeeded()

    def _enter(self, context, s: GraspStatus, mode: GraspMode, note: str = "", **kw):
        t = context.get_time()
        return replace(
            s, mode=mode, t_mode=t, log=s.log + (ModeChange(t, s.mode, mode, note),), **kw
        )

    def _fail(self, context, s, reason: str):
        """DONE without a grasp; the arm holds where it is."""
        here = (self._tcp_pose(context),)
        return self._enter(
            context, s, M.DONE, reason, verdict="failed", reason=reason, waypoints=here
        )

    def _timed_out(self, context, s, limit: float) -> bool:
        return context.get_time() - s.t_mode > limit

    def _on_look(self, context, s):
        if self._touch_status.Eval(context).mode == "look":
            return s
        return self._enter(context, s, M.TOUCH, "cloud latched")

    def _on_touch(self, context, s):
        touch = self._touch_status.Eval(context)
        if touch.mode != "done":
            return s
        n = sum(r.contact is not None for r in touch.touches)
        return self._enter(context, s, M.FUSE, f"{n} contacts ({touch.reason})")

    def _on_fuse(self, context, s):
        est = self._estimate.Eval(context)
        fused = not est.is_empty and est.num_contacts == len(self._contacts.Eval(context))
        if fused and est.mesh is not None:
            return self._enter(
                context,
                s,
                M.PLAN,
                f"GPIS of {est.num_visual} + {est.num_contacts} points",
                estimate=est,
            )
        if self._timed_out(context, s, self._params.fuse_timeout):
            return self._fail(context, s, f"no estimate mesh ({est.status})")
        return s

    def _on_plan(self, context, s):
        status = self._planner_status.Eval(context)
        if status == "no estimate":
            if self._timed_out(context, s, self._params.plan_timeout):
                return self._fail(context, s, "the planner did not answer")
            return s
        if status != "ok":
            return self._fail(context, s, f"planner: {status}")
        n = len(self._candidates.Eval(context))
        return self._enter(context, s, M.RATE, f"{n} candidates")

    def _on_rate(self, context, s):
        scores = np.asarray(self._scores.Eval(context), dtype=float)
        order = best_candidates(scores)
        p, kind, tilted = self._params, "", ""
        down = [-float(c.X_WT[2, 2]) for c in self._candidates.Eval(context)]  # cos from down
        if p.top_only:
            order = [i for i in order if down[i] >= np.cos(np.radians(p.top_angle))]
            kind = "top "
        if p.min_tilt is not None:
            order = [i for i in order if down[i] <= np.cos(np.radians(p.min_tilt))]
            tilted = f" tilted ≥ {p.min_tilt:g}°"
        note = f"{len(order)} {kind}grasps{tilted}, " if kind or tilted else ""
        return self._enter(
            context,
            s,
            M.FILTER,
            note + (f"best score {scores[order[0]]:.3g}" if len(order) else "no scores"),
            order=tuple(int(i) for i in order),
            scores=tuple(float(x) for x in scores),
        )

    def _on_filter(self, context, s):
        p = self._params
        candidates: list[GraspCandidate] = self._candidates.Eval(context)
        q_now = self._plant_state.Eval(context)[self._arm_q]
        left = [i for i in s.order if i not in s.tried][: p.max_ik_candidates]
        tried = s.tried
        for i in left:
            X_grasp = RigidTransform(candidates[i].X_WT)
            start = reachable_grasp_start(
                self._reach, self._key_points, X_grasp, q_now, p.pregrasp_distance, p.pitch_scales
            )
            if start is None:
                tried += (i,)
                continue
            top = float(s.estimate.mesh.vertices[:, 2].max()) if s.estimate.mesh is not None else 0
            pitch = f", pitch × {start.pitch_scale:g}" if start.pitch_scale != 1.0 else ""
            waypoints = safe_waypoints(
                self._tcp_pose(context),
                q_now,
                start.X_pre,
                start.q_pre,
                self._reach,
                self._reach.touching_part,
                top + p.clearance,
            )
            return self._enter(
                context,
                s,
                M.APPROACH,
                f"candidate {i} (rank {s.order.index(i) + 1}, {len(tried) - len(s.tried)} "
                f"unreachable before it{pitch})",
                chosen=i,
                X_grasp=X_grasp,
                X_pre=start.X_pre,
                pitch_scale=start.pitch_scale,
                X_descent=backed_off(start.X_start, -self._descent_beyond_start()),
                waypoints=tuple(waypoints),
                tried=tried,
            )
        return self._fail(
            context, replace(s, tried=tried), f"no reachable candidate among the best {len(tried)}"
        )

    def _reached(self, context, X_target: RigidTransform, tolerance: float) -> bool:
        return pose_reached(self._tcp_pose(context), X_target, tolerance)

    def _on_approach(self, context, s):
        p, t = self._params, context.get_time()
        last = len(s.waypoints) == 1
        if self._reached(
            context, s.waypoints[0], p.pregrasp_tolerance if last else p.waypoint_tolerance
        ):
            if not last:
                return replace(s, waypoints=s.waypoints[1:], t_mode=t)
            if s.t_settle is None:  # settle, then take F0 with the open hand in free space
                return replace(s, t_settle=t)
            if t - s.t_settle >= p.settle_time:
                F0 = np.asarray(self._wrench.Eval(context)[:3], dtype=float).copy()
                return self._enter(
                    context, s, M.DESCEND, "pre-grasp reached", F_free=F0, t_contact=None
                )
            return s
        if t - s.t_mode > p.move_timeout:
            off, turn = pose_error(self._tcp_pose(context), s.waypoints[0])
            note = (
                f"candidate {s.chosen} not reached in {p.move_timeout:g} s ({100 * off:.1f} cm, "
                f"{np.degrees(turn):.0f}° off, {len(s.waypoints)} waypoints left)"
            )
            return self._enter(
                context, s, M.FILTER, note, tried=s.tried + (s.chosen,), chosen=None, t_settle=None
            )
        return s

    def _descent_beyond_start(self) -> float:
        """m the descent goes on past the trajectory's start pose: 0, or with
        ``descend_to_contact`` the trajectory's advance (start → grasp pose) plus it."""
        d = self._params.descend_to_contact
        return 0.0 if d is None else self._key_points.advance_total + d

    def _descent_travel(self, t: float, s) -> float:
        """m along the descent at time ``t`` s (a rest-to-rest trapezoidal profile)."""
        p = self._params
        return trapezoid_travel(t - s.t_mode, s.descent_length, p.descend_speed, p.descend_accel)

    def _on_descend(self, context, s):
        p, t = self._params, context.get_time()
        force = np.linalg.norm(self._wrench.Eval(context)[:3] - s.F_free)
        if self._candidates.Eval(context)[s.chosen].planner == "footprint":
            force = 0.0  # its open thumb lands on the object's top by design: not a stop
        length = s.descent_length
        to_contact = p.descend_to_contact is not None
        if force <= p.contact_threshold and s.t_contact is not None:
            s = replace(s, t_contact=None)  # a jolt, not a contact
        elif force > p.contact_threshold and s.t_contact is None:
            return replace(s, t_contact=t)
        if s.t_contact is not None and t - s.t_contact >= p.contact_hold - 1e-9:
            # the grasp is moved by the travel at the contact's start
            travel = self._descent_travel(s.t_contact, s)
            if to_contact:  # the grasp pose moves to where the open hand felt the contact
                shift = travel - (length - p.descend_to_contact)
                side = "beyond" if shift > 0 else "before"
                note = f"contact felt {100 * abs(shift):.1f} cm {side} the grasp pose"
            else:  # the trajectory starts where the contact was felt
                shift = travel - length
                note = f"contact felt {100 * -shift:.1f} cm early"
            return self._enter(
                context, s, M.GRASP, f"{note} (ΔF {force:.1f} N)", X_grasp=s.moved_grasp(shift)
            )
        travel = self._descent_travel(t, s)
        if (
            s.t_contact is None
            and travel >= length
            and (
                self._reached(context, s.X_descent, p.pregrasp_tolerance)
                or t - s.t_mode > trapezoid_duration(length, p.descend_speed, p.descend_accel) + 1.0
            )
        ):
            if to_contact:
                note = (
                    f"no contact within {100 * p.descend_to_contact:.1f} cm beyond the grasp pose"
                )
                return self._enter(
                    context, s, M.GRASP, note, X_grasp=s.moved_grasp(p.descend_to_contact)
                )
            return self._enter(context, s, M.GRASP, "start pose reached")
        return s

    def _on_grasp(self, context, s):
        if context.get_time() - s.t_mode >= self._key_points.closing_end:
            return self._enter(context, s, M.LIFT, "hand closed")
        if self._timed_out(context, s, self._duration + self._params.grasp_timeout):
            return self._fail(context, s, "grasp trajectory timed out")
        return s

    def _on_lift(self, context, s):
        if self._traj_done.Eval(context)[0] > 0.5:
            return self._enter(context, s, M.HOLD, "lifted")
        if self._timed_out(context, s, self._duration + self._params.grasp_timeout):
            return self._fail(context, s, "lift timed out")
        return s

    def _on_hold(self, context, s):
        if context.get_time() - s.t_mode < self._params.hold_time:
            return s
        weight = float(np.linalg.norm(self._wrench.Eval(context)[:3]) - np.linalg.norm(s.F_free))
        # [finger closure, reference, thumb closure, reference] → the two closures
        t = self._tendons.Eval(context)[::2] if self._tendons.HasValue(context) else None
        s = replace(s, weight_N=weight, hand_closure=None if t is None else tuple(map(float, t)))
        verdict, why = self._params.hold_verdict(weight, s.hand_closure)
        c = s.hand_closure
        note = f"{verdict}: wrist F/T {weight:+.2f} N" + (
            f", closure {c[0]:.2f}/{c[1]:.2f}" if c else ""
        )
        return self._enter(context, s, M.DONE, note, verdict=verdict, reason=why)

    def _on_done(self, context, s):
        return s

    # Outputs.
    def _calc_X(self, context: Context, output: AbstractValue) -> None:
        s = self._status(context)
        if s.mode in (M.LOOK, M.TOUCH, M.FUSE, M.PLAN, M.RATE, M.FILTER):
            X = self._touch_X.Eval(context)
        elif s.mode is M.APPROACH or (s.mode is M.DONE and s.weight_N is None):
            X = s.waypoints[0]
        elif s.mode is M.DESCEND:
            X = s.descent_pose(self._descent_travel(context.get_time(), s))
        else:
            X = self._traj_X.Eval(context)
        output.set_value(X)

    def _hand(self, context: Context) -> tuple[float, float]:
        s = self._status(context)
        if self._grasping(s):
            return (
                float(self._traj_finger.Eval(context)[0]),
                float(self._traj_thumb.Eval(context)[0]),
            )
        return self._preshape(context, s)

    def _preshape(self, context: Context, s: GraspStatus) -> tuple[float, float]:
        """The chosen candidate's pre-shape (finger, thumb tendon fractions); open before."""
        if s.chosen is None:
            return 0.0, 0.0
        pre = self._candidates.Eval(context)[s.chosen].preshape_tendon
        return float(pre[0]), float(pre[1])


_EMPTY = GpisEstimate()
