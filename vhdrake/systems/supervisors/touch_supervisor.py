"""TouchSupervisor: stage S2 (thesis §4.2.2) executed by the ARMAR-6 station's right arm.

The touching part is the tip of the open middle finger
(:func:`~vhdrake.robot.fingertips.middle_fingertip`). A touch: the TCP goes up, across and
down to the pre-touch pose (fingertip at ``plan.start``, fingers along ``plan.direction``),
settles, arms the :class:`~vhdrake.systems.sensors.contact_detector.ContactDetector` (F0
latched there), moves along the direction at ``touch_speed`` until the detector reports
contact or ``max_travel`` is exceeded (a miss), then retreats to the pre-touch pose.

Targets lie on the side the head camera did not see (its position is latched with the cloud).
They are planned by :func:`~vhdrake.exploration.reachable_touch.plan_reachable_touch` with
the right arm's reach model (:class:`~vhdrake.control.reach.RightArmReach`: a cone of finger
directions, then IK of the pre-touch pose); when every plan offered fails IK, planning is
repeated with their targets excluded (``ik_replans`` rounds). The transit follows the
joint-space path to the IK solution (:func:`~vhdrake.control.reach.safe_waypoints`), and at
the pre-touch pose the measured fingertip (the open fingers sag) is shifted onto
``plan.start`` before arming. The contact is recorded with the estimate's normal at the
target (``target_normal_W``), and each approach with the measured fingertips of the whole
hand (:class:`TouchRecord`), for the geometric version of the touch.

The planning and geometry live in those modules; this LeafSystem only sequences. All in W,
m, s.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.perception import PointCloud
from pydrake.systems.framework import BasicVector, Context, EventStatus, LeafSystem, State
from pydrake.systems.sensors import ImageDepth32F

from vhdrake.control.reach import RightArmReach, pose_reached, safe_waypoints
from vhdrake.core.contact import contacts_to_arrays
from vhdrake.exploration.reachable_touch import plan_reachable_touch
from vhdrake.exploration.visuo_haptic import TouchPlanParams
from vhdrake.perception.free_space import DepthView
from vhdrake.perception.object_cloud import make_point_cloud
from vhdrake.robot import armar6 as A
from vhdrake.robot.fingertips import (
    FINGERTIP_BODY,
    TouchingPart,
    open_fingertips,
    touch_frame_rotation,
)
from vhdrake.surface.estimate import GpisEstimate
from vhdrake.systems import seed_parameter
from vhdrake.systems.supervisors.touch_status import SupervisorStatus, TouchRecord

logger = logging.getLogger(__name__)


def _note(old: SupervisorStatus, new: SupervisorStatus) -> str:
    """``: what happened`` in the log line of a mode change from ``old`` to ``new`` (m)."""
    if new.mode == "move":
        return f": touch {len(new.plans)}, target {np.round(new.plan.target, 3).tolist()} m"
    if new.mode == "retreat":  # where the touch ended, and whether it counts as a miss
        c, what = new.touches[-1].contact, "a miss" if new.misses > old.misses else "contact"
        where = ", no contact" if c is None else f" at {np.round(c.p_W, 3).tolist()} m"
        return f": {what}{where}"
    return f": {new.reason}" if new.mode == "done" else ""


@dataclass(frozen=True, kw_only=True)
class TouchSupervisorParams:
    """Sequencing of the S2 touches (units in comments)."""

    num_touches: int = 3  # default of the context parameter: stop after this many contacts
    # Touch planning; touch_radius is set from the touching part by the supervisor. An
    # approach of max_travel lowers the hand by max_travel · |d_z|, and the thumb and pinky
    # must clear the table all along: 12 cm (standoff + 4 cm for an estimate that bulges
    # beyond the unseen face) keeps targets 5 cm above the table reachable; targets 1.5 cm
    # above the table (the hand's clearance). free_margin off: the station's estimate has no
    # free-space evidence yet, its thin-plate bulge behind the default box lies in space the
    # camera saw empty, and the depth view would reject every target there.
    plan: TouchPlanParams = field(
        default_factory=lambda: TouchPlanParams(
            max_travel=0.12, table_margin=0.015, free_margin=None
        )
    )
    touch_speed: float = 0.03  # m/s, constant approach speed along the direction
    settle_time: float = 0.3  # s, at the pre-touch pose before arming
    arm_lead: float = 0.05  # s, armed (F0 latched) before the approach starts
    clearance: float = 0.1  # m, transit height above the visual cloud's top
    waypoint_tolerance: float = 0.01  # m, intermediate waypoint reached
    pretouch_tolerance: float = 0.003  # m (and 10 × this in rad), pre-touch pose reached
    move_timeout: float = 8.0  # s, a waypoint not reached by then: the target is unreachable
    max_attempts: int | None = None  # planned touches before giving up (None: touches + 2)
    ik_replans: int = 2  # replanning rounds (targets that failed IK excluded), then "no target"
    seed: int = 0  # default of the context parameter: rng of the RND strategy and IGEF's ties

    def __post_init__(self):
        for name in ("num_touches", "ik_replans"):
            if (v := getattr(self, name)) < 0:
                raise ValueError(f"TouchSupervisorParams.{name}: expected ≥ 0, got {v}")
        for name in ("touch_speed", "settle_time", "clearance", "waypoint_tolerance"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"TouchSupervisorParams.{name}: expected > 0, got {v!r}")
        if (m := self.max_attempts) is not None and (type(m) is not int or m < 1):
            raise ValueError(f"TouchSupervisorParams.max_attempts: expected ≥ 1, got {m!r}")

    def attempts(self, touches: int) -> int:
        """Planned touches allowed for ``touches`` contacts (a miss costs 8–20 s simulated)."""
        return self.max_attempts if self.max_attempts is not None else touches + 2


class TouchSupervisor(LeafSystem):
    """Sequences the S2 touches of the right hand on the station (see the module docstring).

    Input ports:
        visual_cloud: ``PointCloud`` in W with normals (ObjectCloudExtractor); latched once
            it holds ``min_visual_points`` points.
        X_WC: ``RigidTransform``, the head camera's pose in W; its position is latched with
            the cloud (targets face away from it).
        depth_image: ``ImageDepth32F`` (m) of the head camera, optional: with ``camera_K``
            given and this port connected, it is latched with the cloud as a
            :class:`~vhdrake.perception.free_space.DepthView`, and targets the camera saw
            as empty are skipped (``params.plan.free_margin``).
        estimate: ``GpisEstimate`` (GpisEstimator fed by this system's latched cloud and the
            detector's contacts); planning waits until it includes all contacts.
        contacts: ``list[Contact]`` from the ContactDetector.
        body_poses: the plant's body poses (``plant.body_poses``), for the measured TCP pose.
        plant_state: the plant's state [q; v] (``plant.state``), for the arm's positions.
    Output ports:
        X_WG_desired: ``RigidTransform``, commanded pose of the ``right_tcp`` frame in W.
        armed: 1-vector, 1 while a touch is expected (ContactDetector ``armed``).
        approach_direction_W: 3-vector, unit direction of the current touch in W.
        target_normal_W: 3-vector, the estimate's outward unit normal at the current target
            in W (ContactDetector ``normal_W``: the normal recorded with the contact).
        latched_cloud: ``PointCloud``, the visual cloud the touches were planned from.
        status: :class:`SupervisorStatus`.
    State:
        one abstract :class:`SupervisorStatus`.
    Parameters:
        numeric [number of touches] (default ``params.num_touches``; :meth:`set_num_touches`);
        numeric [seed] (default ``params.seed``; :meth:`set_seed`).

    A periodic unrestricted update every ``period`` s advances the mode; planning (GPIS
    candidates, IGEF, IK) runs inside it.
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        scene_graph,
        robot_config,
        params: TouchSupervisorParams | None = None,
        support_z: float | None = None,
        period: float = 0.01,
        min_visual_points: int = 10,
        camera_K=None,
    ):
        super().__init__()
        if not (np.isfinite(period) and period > 0):
            raise ValueError(f"period: expected a positive period in s, got {period}")
        self._tips = open_fingertips(plant, scene_graph)
        self._part = next(t for t in self._tips if t.body == FINGERTIP_BODY)
        params = params or TouchSupervisorParams()
        self._params = replace(params, plan=replace(params.plan, touch_radius=self._part.radius))
        self._reach = RightArmReach(robot_config, self._part, table_z=support_z)
        self._support_z, self._min_points = support_z, int(min_visual_points)
        self._K = None if camera_K is None else np.asarray(camera_K, dtype=np.float64)
        tcp = plant.GetFrameByName("right_tcp")
        self._tcp_body = int(tcp.body().index())
        self._tip_bodies = [int(plant.GetBodyByName(t.body).index()) for t in self._tips]
        self._tip_body = int(plant.GetBodyByName(self._part.body).index())
        self._X_BG = tcp.GetFixedPoseInBodyFrame()
        self._X_WG0 = tcp.CalcPoseInWorld(plant.CreateDefaultContext())

        self._touches = self.DeclareNumericParameter(BasicVector([float(params.num_touches)]))
        self._seed_index = seed_parameter.declare_seed_parameter(self, params.seed)
        self._cloud_port = self.DeclareAbstractInputPort(
            "visual_cloud", AbstractValue.Make(PointCloud())
        )
        self._camera_port = self.DeclareAbstractInputPort(
            "X_WC", AbstractValue.Make(RigidTransform())
        )
        self._estimate_port = self.DeclareAbstractInputPort(
            "estimate", AbstractValue.Make(GpisEstimate())
        )
        self._depth_port = self.DeclareAbstractInputPort(
            "depth_image", AbstractValue.Make(ImageDepth32F())
        )
        self._contacts_port = self.DeclareAbstractInputPort("contacts", AbstractValue.Make([]))
        self._poses_port = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()])
        )
        self._plant_state_port = self.DeclareVectorInputPort(
            "plant_state", plant.num_positions() + plant.num_velocities()
        )
        robot = tcp.model_instance()
        self._arm_q = np.array(A.joint_position_indices(plant, robot, A.arm_joint_names("right")))
        self._state = self.DeclareAbstractState(AbstractValue.Make(SupervisorStatus()))
        ticket = {self.abstract_state_ticket(self._state), self.time_ticket()}
        self._X_port = self.DeclareAbstractOutputPort(
            "X_WG_desired",
            lambda: AbstractValue.Make(RigidTransform()),
            self._calc_X,
            prerequisites_of_calc=ticket,
        )
        self._armed_port = self.DeclareVectorOutputPort(
            "armed", 1, self._calc_armed, prerequisites_of_calc=ticket
        )
        self._direction_port = self.DeclareVectorOutputPort(
            "approach_direction_W", 3, self._calc_direction, prerequisites_of_calc=ticket
        )
        self._latched_port = self.DeclareAbstractOutputPort(
            "latched_cloud",
            lambda: AbstractValue.Make(PointCloud()),
            self._calc_latched,
            prerequisites_of_calc={self.abstract_state_ticket(self._state)},
        )
        self._status_port = self.DeclareAbstractOutputPort(
            "status",
            lambda: AbstractValue.Make(SupervisorStatus()),
            lambda ctx, out: out.set_value(self._status(ctx)),
            prerequisites_of_calc={self.abstract_state_ticket(self._state)},
        )
        self._normal_port = self.DeclareVectorOutputPort(
            "target_normal_W", 3, self._calc_normal, prerequisites_of_calc=ticket
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)

    # Accessors.
    def visual_cloud_input_port(self):
        return self._cloud_port

    def camera_pose_input_port(self):
        return self._camera_port

    def estimate_input_port(self):
        return self._estimate_port

    def depth_image_input_port(self):
        return self._depth_port

    def contacts_input_port(self):
        return self._contacts_port

    def body_poses_input_port(self):
        return self._poses_port

    def plant_state_input_port(self):
        return self._plant_state_port

    def X_WG_desired_output_port(self):
        return self._X_port

    def armed_output_port(self):
        return self._armed_port

    def approach_direction_output_port(self):
        return self._direction_port

    def target_normal_output_port(self):
        return self._normal_port

    def latched_cloud_output_port(self):
        return self._latched_port

    def status_output_port(self):
        return self._status_port

    @property
    def touching_part(self) -> TouchingPart:
        return self._part

    @property
    def fingertips(self) -> list[TouchingPart]:
        """The open hand's fingertips (:func:`open_fingertips`; the middle one is
        :attr:`touching_part`)."""
        return self._tips

    @property
    def params(self) -> TouchSupervisorParams:
        return self._params

    @property
    def reach(self) -> RightArmReach:
        return self._reach

    def num_touches(self, context: Context) -> int:
        return int(context.get_numeric_parameter(self._touches)[0])

    def set_num_touches(self, context: Context, num_touches: int) -> None:
        """Stop after ``num_touches`` contacts in runs from ``context`` (this system's)."""
        if num_touches < 0:
            raise ValueError(f"num_touches: expected ≥ 0, got {num_touches}")
        context.get_mutable_numeric_parameter(self._touches).SetAtIndex(0, float(num_touches))

    def set_seed(self, context: Context, seed: int) -> None:
        """Sets the planning seed (RND strategy, IGEF ties) in this system's ``context``."""
        seed_parameter.set_seed(context, self._seed_index, seed)

    def seed(self, context: Context) -> int:
        """The planning seed in this system's ``context`` (default ``params.seed``)."""
        return seed_parameter.get_seed(context, self._seed_index)

    # Sequencing.
    def _status(self, context: Context) -> SupervisorStatus:
        return context.get_abstract_state(self._state).get_value()

    def _tcp_pose(self, context: Context) -> RigidTransform:
        return self._poses_port.Eval(context)[self._tcp_body].multiply(self._X_BG)

    def _update(self, context: Context, state: State) -> EventStatus:
        s = self._status(context)
        new = getattr(self, f"_on_{s.mode}")(context, s)
        if new is s:
            return EventStatus.DidNothing()
        if new.mode != s.mode:  # each mode change at INFO: simulated time, mode, note
            logger.info("%.2f s: touch %s%s", context.get_time(), new.mode.upper(), _note(s, new))
        state.get_mutable_abstract_state(self._state).set_value(new)
        return EventStatus.Succeeded()

    def _on_look(self, context, s):
        cloud = self._cloud_port.Eval(context)
        if cloud.size() < self._min_points or not cloud.has_normals():
            return s
        visual = (np.asarray(cloud.xyzs(), float).T.copy(), np.asarray(cloud.normals(), float).T)
        X_WC = self._camera_port.Eval(context)
        view = None
        if self._K is not None and self._depth_port.HasValue(context):
            depth = np.array(self._depth_port.Eval(context).data, dtype=np.float64)
            view = DepthView(depth=depth, K=self._K, X_WC=X_WC.GetAsMatrix4())
        return replace(
            s,
            mode="plan",
            visual=visual,
            viewpoint=X_WC.translation().copy(),
            view=view,
            t_mode=context.get_time(),
        )

    def _on_plan(self, context, s):
        p, touches = self._params, self.num_touches(context)
        contacts = list(self._contacts_port.Eval(context))
        estimate = self._estimate_port.Eval(context)
        if len(contacts) >= touches:
            return replace(s, mode="done", plan=None, reason="touches done")
        if len(s.plans) >= p.attempts(touches):
            return replace(s, mode="done", plan=None, reason="out of attempts")
        if estimate.is_empty or estimate.num_contacts != len(contacts):
            return s  # the estimator has not fused the latest contact yet
        X_now = self._tcp_pose(context)
        cp, cn = contacts_to_arrays(contacts)
        rng = np.random.default_rng([self.seed(context), len(s.plans)])
        plan, solution, unreachable = plan_reachable_touch(
            estimate,
            np.vstack([s.visual[0], cp]),
            np.vstack([s.visual[1], cn]),
            X_now.multiply(self._part.p_GT),
            touch_frame_rotation(X_now.rotation()),
            p.plan,
            self._reach,
            support_z=self._support_z,
            failed_targets=s.failed_targets + s.unreachable,
            viewpoint=s.viewpoint,
            rng=rng,
            view=s.view,
        )
        unreachable = s.unreachable + tuple(unreachable)
        if plan is None and len(unreachable) > len(s.unreachable) and s.replans < p.ik_replans:
            # Every plan offered failed IK: plan again with those targets excluded.
            return replace(s, unreachable=unreachable, replans=s.replans + 1)
        if plan is None:
            return replace(s, mode="done", plan=None, unreachable=unreachable, reason="no target")
        X_pre, q_pre = solution
        z_clear = float(s.visual[0][:, 2].max()) + p.clearance
        lift = max(0.0, z_clear - min(X_pre.translation()[2], plan.start[2]))
        above = self._reach.solve(
            plan.start + [0.0, 0.0, lift], plan.direction, q_pre, normal=plan.normal
        )
        q_now = self._plant_state_port.Eval(context)[self._arm_q]
        q_above = q_pre if above is None else above[1]
        waypoints = tuple(
            safe_waypoints(X_now, q_now, X_pre, q_above, self._reach, self._part, z_clear)
        )
        return replace(
            s,
            mode="move",
            plan=plan,
            plans=s.plans + (plan,),
            unreachable=unreachable,
            waypoints=waypoints,
            t_mode=context.get_time(),
            n_before=len(contacts),
            replans=0,
        )

    def _reached(self, context, X_target: RigidTransform, tolerance: float) -> bool:
        return pose_reached(self._tcp_pose(context), X_target, tolerance)

    def _on_move(self, context, s):
        p, t = self._params, context.get_time()
        last = len(s.waypoints) == 1
        tol = p.pretouch_tolerance if last else p.waypoint_tolerance
        if self._reached(context, s.waypoints[0], tol):
            if last:
                return replace(s, mode="settle", t_mode=t)
            return replace(s, waypoints=s.waypoints[1:], t_mode=t)
        if t - s.t_mode > p.move_timeout:  # the arm cannot get there: give the target up
            return replace(
                s,
                mode="plan",
                unreachable=s.unreachable + (s.plan.target,),
                t_mode=t,
            )
        return s

    def _on_settle(self, context, s):
        t = context.get_time()
        if t - s.t_mode < self._params.settle_time:
            return s
        # The open fingers sag under gravity and contact: put the measured fingertip (not the
        # kinematic one) on the planned start by shifting the TCP command (at most twice).
        p_WT = self._poses_port.Eval(context)[self._tip_body].multiply(self._part.p_BT)
        error = s.plan.start - p_WT
        if np.linalg.norm(error) > 1e-3 and s.corrections < 2:
            X = s.waypoints[0]
            shifted = RigidTransform(X.rotation(), X.translation() + error)
            return replace(s, waypoints=(shifted,), t_mode=t, corrections=s.corrections + 1)
        poses = self._poses_port.Eval(context)
        tips = np.array(
            [poses[b].multiply(t.p_BT) for b, t in zip(self._tip_bodies, self._tips, strict=True)]
        )
        record = TouchRecord(s.plan, self._tcp_pose(context), tips - p_WT)
        return replace(s, mode="approach", t_mode=t, corrections=0, touches=s.touches + (record,))

    def _travel(self, context, s) -> float:
        t = context.get_time() - s.t_mode - self._params.arm_lead
        return float(np.clip(self._params.touch_speed * t, 0.0, self._params.plan.max_travel))

    def _on_approach(self, context, s):
        p, t = self._params, context.get_time()
        contacts = self._contacts_port.Eval(context)
        if len(contacts) > s.n_before:
            miss = np.linalg.norm(contacts[-1].p_W - s.plan.target) > p.plan.miss_distance
            touched = replace(s.touches[-1], contact=contacts[-1])
            return replace(
                s,
                mode="retreat",
                touches=s.touches[:-1] + (touched,),
                misses=s.misses + int(miss),
                failed_targets=s.failed_targets + ((s.plan.target,) if miss else ()),
                t_mode=t,
            )
        if t - s.t_mode - p.arm_lead > p.plan.max_travel / p.touch_speed + p.settle_time:
            return replace(
                s,
                mode="retreat",
                misses=s.misses + 1,
                failed_targets=s.failed_targets + (s.plan.target,),
                t_mode=t,
            )
        return s

    def _on_retreat(self, context, s):
        if self._reached(context, s.waypoints[0], self._params.waypoint_tolerance):
            return replace(s, mode="plan", t_mode=context.get_time())
        return s

    def _on_done(self, context, s):
        return s

    # Outputs.
    def _calc_X(self, context: Context, output: AbstractValue) -> None:
        s = self._status(context)
        if s.mode in ("look", "plan", "done") and not s.waypoints:
            X = self._X_WG0
        elif s.mode == "approach":
            X_pre = s.waypoints[0]
            X = RigidTransform(
                X_pre.rotation(), X_pre.translation() + self._travel(context, s) * s.plan.direction
            )
        else:
            X = s.waypoints[0]
        output.set_value(X)

    def _calc_armed(self, context: Context, output) -> None:
        output.SetFromVector([1.0 if self._status(context).mode == "approach" else 0.0])

    def _calc_direction(self, context: Context, output) -> None:
        s = self._status(context)
        output.SetFromVector(s.plan.direction if s.plan is not None else [0.0, 0.0, -1.0])

    def _calc_normal(self, context: Context, output) -> None:
        s = self._status(context)
        output.SetFromVector(s.plan.normal if s.plan is not None else [0.0, 0.0, 1.0])

    def _calc_latched(self, context: Context, output: AbstractValue) -> None:
        s = self._status(context)
        output.set_value(make_point_cloud(*s.visual) if s.visual else PointCloud())
