"""TouchSupervisor: stage S2 (thesis §4.2.2) executed by the ARMAR-6 station's right arm.

The touching part is the tip of the open middle finger (the longest finger: it leads the
others by ≥ 12 mm when the fingers point along the approach), modelled for planning as a
sphere of the finger capsule's radius (:func:`middle_fingertip`). A touch: the TCP goes up,
across and down to the pre-touch pose (fingertip at ``plan.start``, fingers along
``plan.direction``), settles, arms the :class:`~vhdrake.systems.sensors.contact_detector.ContactDetector`
(F0 latched there), moves along the direction at ``touch_speed`` until the detector reports
contact or ``max_travel`` is exceeded (a miss), then retreats to the pre-touch pose.

Targets lie on the side the head camera did not see (its position is latched with the cloud).
Reachability: each candidate is touched along the finger direction closest to its inward
normal within the hand's reachable cone (:class:`ReachCone`: fingers pointing down and/or
inward, never back at the robot), so faces turned away from the robot are touched obliquely;
candidates without such a direction within the cone's obliquity are never rated. The
best-rated plans are checked by inverse kinematics of the pre-touch pose
(:class:`RightArmReach`) in rating order; when all fail, planning is repeated with their
targets excluded (``ik_replans`` rounds). The IK also picks the hand's roll about the
approach (finger row horizontal, arm near its nominal posture and away from joint limits);
the transit follows the joint-space path to that solution, and at the pre-touch pose the
measured fingertip (the open fingers sag) is shifted onto ``plan.start`` before arming.
The contact is recorded with the estimate's normal at the target (``target_normal_W``).

The other fingertips move with the middle one and may touch first (e.g. the index on an edge
next to a face touched obliquely): :func:`open_fingertips` and :func:`hand_spheres` give
them all as spheres for the geometric version of a planned touch
(:func:`~vhdrake.exploration.geometric_touch.sweep_spheres` from ``plan.start`` at the pre-touch orientation).

Pure geometry lives in plain functions; the LeafSystem only sequences. All in W, m, s.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Capsule
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import MultibodyPlant
from pydrake.perception import PointCloud
from pydrake.solvers import Solve
from pydrake.systems.framework import BasicVector, Context, EventStatus, LeafSystem, State

from vhdrake import exploration as ex
from vhdrake.core.contact import Contact, contacts_to_arrays
from vhdrake.exploration.visuo_haptic import TouchPlan, TouchPlanParams, plan_touch
from vhdrake.perception.object_cloud import make_point_cloud
from vhdrake.robot import armar6 as A
from vhdrake.surface.estimate import GpisEstimate

FINGERTIP_BODY = "HandR_Middle3_link"


# ----------------------------------------------------------------------------- pure geometry
@dataclass(frozen=True)
class TouchingPart:
    """The hand's touching part as a sphere: centre ``p_GT`` (3,) in the TCP frame G (m) with
    the fingers open (kinematically), the same centre ``p_BT`` in the frame of the plant body
    named ``body``, and ``radius`` (m)."""

    p_GT: np.ndarray
    radius: float
    body: str
    p_BT: np.ndarray


FINGERTIP_BODIES = tuple(f"HandR_{f}3_link" for f in A.FINGER_NAMES) + ("HandR_Thumb2_link",)


def open_fingertips(plant: MultibodyPlant, scene_graph, bodies=FINGERTIP_BODIES) -> list:
    """The open right hand's fingertips of ``plant`` (its ``scene_graph`` holds the geometry),
    one :class:`TouchingPart` per body of ``bodies`` (default: index, middle, ring and pinky
    distal segments, thumb distal segment): the centre of the collision capsule's end cap
    farther from the body's origin (its joint), with the capsule's radius, fingers open."""
    inspector = scene_graph.model_inspector()
    ctx = plant.CreateDefaultContext()
    for name in A.finger_joint_names("right") + A.thumb_joint_names("right"):
        plant.GetJointByName(name).set_angle(ctx, 0.0)
    X_GW = plant.GetFrameByName("right_tcp").CalcPoseInWorld(ctx).inverse()
    parts = []
    for name in bodies:
        body = plant.GetBodyByName(name)
        capsules = [
            (inspector.GetShape(g), inspector.GetPoseInFrame(g))
            for g in plant.GetCollisionGeometriesForBody(body)
            if isinstance(inspector.GetShape(g), Capsule)
        ]
        if len(capsules) != 1:
            raise ValueError(f"{name}: expected one collision capsule, got {len(capsules)}")
        shape, X_BS = capsules[0]
        ends = [X_BS.multiply([0.0, 0.0, s * shape.length() / 2]) for s in (1.0, -1.0)]
        p_BT = max(ends, key=np.linalg.norm)  # capsule axis is its z
        p_WT = body.body_frame().CalcPoseInWorld(ctx).multiply(p_BT)
        parts.append(TouchingPart(X_GW.multiply(p_WT), float(shape.radius()), name, p_BT))
    return parts


def middle_fingertip(plant: MultibodyPlant, scene_graph) -> TouchingPart:
    """The open middle fingertip (:func:`open_fingertips`): the planned touching part."""
    return open_fingertips(plant, scene_graph, (FINGERTIP_BODY,))[0]


def hand_spheres(tips, part: TouchingPart, R_WG) -> tuple[np.ndarray, np.ndarray]:
    """The fingertips ``tips`` (TouchingParts) as spheres for
    :func:`~vhdrake.exploration.geometric_touch.sweep_spheres` swept with ``part``'s centre, the TCP frame at
    orientation ``R_WG``: centres relative to ``part``'s (K, 3), W, m, and radii (K,), m."""
    R = np.asarray(R_WG.matrix() if isinstance(R_WG, RotationMatrix) else R_WG, dtype=float)
    offsets = np.array([R @ (t.p_GT - part.p_GT) for t in tips]).reshape(-1, 3)
    return offsets, np.array([t.radius for t in tips])


def touch_frame_rotation(R_WG) -> np.ndarray:
    """R_WF (3, 3) of the touching part as :func:`plan_touch` wants it: +z away from the
    touching side, i.e. against the fingers (−x of the TCP frame G)."""
    R = np.asarray(R_WG.matrix() if isinstance(R_WG, RotationMatrix) else R_WG, dtype=float)
    return np.column_stack([R[:, 2], R[:, 1], -R[:, 0]])


def closest_direction_in_cone(u, caps) -> np.ndarray:
    """Unit directions (K, 3) closest to unit ``u`` (K, 3) among those satisfying every cap
    ``a · d ≥ c`` of ``caps`` (a list of (a unit (3,) or (K, 3), c float or (K,))); NaN rows
    where no direction satisfies them all. Exact: the optimum is ``u`` itself, the closest
    point of one cap's boundary circle, or a point where two boundary circles cross."""
    u = np.asarray(u, dtype=float).reshape(-1, 3)
    k = len(u)
    caps = [
        (np.broadcast_to(np.asarray(a, dtype=float), (k, 3)), np.broadcast_to(c, (k,)))
        for a, c in caps
    ]
    options = [u]
    for a, c in caps:  # the closest point of the circle a · d = c
        w = u - np.sum(u * a, axis=1, keepdims=True) * a
        along = np.linalg.norm(w, axis=1) < 1e-9  # u ∥ a: any perpendicular will do
        w[along] = np.cross(a[along], [0.3, 0.5, 0.8])
        w /= np.linalg.norm(w, axis=1, keepdims=True)
        s = np.sqrt(np.clip(1.0 - c**2, 0.0, None))[:, None]
        options.append(c[:, None] * a + s * w)
    for i, (a1, c1) in enumerate(caps):  # where two circles cross
        for a2, c2 in caps[i + 1 :]:
            g = np.sum(a1 * a2, axis=1)
            axis = np.cross(a1, a2)
            sin2 = np.sum(axis**2, axis=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                alpha, beta = (c1 - g * c2) / sin2, (c2 - g * c1) / sin2
                gamma = np.sqrt((1.0 - alpha * c1 - beta * c2) / sin2)  # NaN: no crossing
                q = alpha[:, None] * a1 + beta[:, None] * a2
                options += [q + gamma[:, None] * axis, q - gamma[:, None] * axis]
    options = np.stack(options)  # (M, K, 3)
    ok = np.all(np.isfinite(options), axis=2)
    for a, c in caps:
        ok &= np.sum(options * a, axis=2) >= c - 1e-9
    score = np.where(ok, np.sum(options * u, axis=2), -np.inf)
    best = options[np.argmax(score, axis=0), np.arange(k)]
    best[~np.any(ok, axis=0)] = np.nan
    return best


@dataclass(frozen=True, kw_only=True)
class ReachCone:
    """The finger directions d (unit, W) the right hand can touch along, and how oblique a
    touch may be.

    Reachable: not upwards (d_z ≤ ``max_up``) and not back at the robot (d · ô ≥ ``min_out``,
    ô the horizontal unit vector from the right shoulder to the target). The fingers may point
    down and/or inward, so the hand reaches over and around the object; facing faces the
    camera did not see (its right side, the top edge of its back) are touched squarely or
    obliquely from above. At most ``max_obliquity`` rad between d and the inward normal:
    beyond 70° the touch mostly slides along the face (the contact moves by the detection
    delay × the tangential speed, and an estimate that is 1 cm off in depth shifts the contact
    by tan(70°) ≈ 2.7 cm along the face). Measured with :class:`RightArmReach`'s IK on a
    box at the default scenario's place: no reachable direction has d · ô < −0.1 or d_z > 0.45.
    """

    max_up: float = -0.35
    min_out: float = 0.4
    max_turn: float = np.deg2rad(60.0)
    max_obliquity: float = np.deg2rad(70.0)

    def __post_init__(self):
        if not (0.0 < self.max_obliquity < np.pi / 2):
            raise ValueError(
                f"ReachCone.max_obliquity: expected an angle in (0, π/2) rad, "
                f"got {self.max_obliquity!r}"
            )
        if not (0.0 < self.max_turn <= np.pi):
            raise ValueError(
                f"ReachCone.max_turn: expected an angle in (0, π] rad, got {self.max_turn!r}"
            )
        for name in ("max_up", "min_out"):
            if not (-1.0 < getattr(self, name) < 1.0):
                raise ValueError(f"ReachCone.{name}: expected a cosine in (−1, 1)")

    def directions(self, points, normals, p_W_shoulder, x_nominal) -> tuple[np.ndarray, np.ndarray]:
        """For targets ``points`` with outward unit ``normals`` (K, 3), W: the reachable
        direction closest to −normal (K, 3) and whether it is within ``max_obliquity`` (K,)
        (elsewhere the direction is −normal)."""
        inward = -np.asarray(normals, dtype=float).reshape(-1, 3)
        out = np.asarray(points, dtype=float).reshape(-1, 3) - np.asarray(p_W_shoulder, float)
        out[:, 2] = 0.0
        out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-9)
        caps = [
            ([0.0, 0.0, -1.0], -self.max_up),
            (out, self.min_out),
            (np.asarray(x_nominal, dtype=float), np.cos(self.max_turn)),
        ]
        d = closest_direction_in_cone(inward, caps)
        ok = np.all(np.isfinite(d), axis=1)
        ok[ok] &= np.sum(d[ok] * inward[ok], axis=1) >= np.cos(self.max_obliquity)
        return np.where(ok[:, None], d, inward), ok


class RightArmReach:
    """Inverse kinematics of ARMAR-6's right arm for pre-touch poses.

    Uses its own robot-only plant with the scenario's posture (torso, head, left arm and
    fingers held there). :meth:`solve` finds arm joint positions that put the touching part
    at ``p_WT`` with the fingers along ``direction_W`` (within ``angle_tol`` rad), the finger
    row (G's y) within ``max_row_tilt`` rad of horizontal and, given the target's outward
    ``normal``, within ``row_tol`` rad of its tangent plane (so no other finger leads the
    middle one onto a face approached obliquely) and, given ``table_z`` (m), the open
    thumb's and the pinky's tips at least ``table_margin`` (+ ``descent``, m: how far the
    approach from this pose will lower the hand) above the table; closest to the
    nominal arm posture and ``limit_margin`` rad inside the joint limits, tried from the
    nominal posture and ``extra_seeds`` perturbed ones (fixed seed). Returns the resulting
    TCP pose X_WG and the arm joint positions (8,), or None when every attempt fails.
    :meth:`pose` is the TCP pose at arm positions q (8,). :meth:`approach` is the fast reach
    model of :func:`~vhdrake.exploration.visuo_haptic.plan_touch` (``cone`` about the right shoulder).
    """

    def __init__(
        self,
        robot_config,
        part: TouchingPart,
        table_z: float | None = None,
        angle_tol: float = 0.02,
        max_row_tilt: float = 0.4,
        table_margin: float = 0.02,
        limit_margin: float = 0.1,
        extra_seeds: int = 2,
        row_tol: float = 0.3,
        cone: ReachCone | None = None,
    ):
        self.cone = cone or ReachCone()
        plant = MultibodyPlant(0.0)
        instance = A.add_armar6(plant, posture=robot_config.posture)
        if robot_config.joint_positions:
            A.set_default_posture(plant, instance, robot_config.joint_positions)
        plant.Finalize()
        self._plant, self._part, self._angle_tol = plant, part, float(angle_tol)
        self._max_row_tilt, self._table = float(max_row_tilt), table_z
        self._table_margin, self._row_tol = float(table_margin), float(row_tol)
        self._q0 = plant.GetDefaultPositions()
        self._arm = np.array(A.joint_position_indices(plant, instance, A.arm_joint_names("right")))
        # Joint limits shrunk by ``limit_margin`` rad: a solution at a limit stalls the
        # Cartesian controller's joint-limit clipping on the way there. Continuous joints
        # (limits beyond ±1000 rad) stay within ±π of the nominal posture: a wound-up solution
        # has an unwound twin, and the controller would not get there.
        q0_arm = self._q0[self._arm]
        lower = plant.GetPositionLowerLimits()[self._arm]
        upper = plant.GetPositionUpperLimits()[self._arm]
        continuous = (lower < -1e3) | (upper > 1e3)
        self._lower = np.where(continuous, q0_arm - np.pi, lower + limit_margin)
        self._upper = np.where(continuous, q0_arm + np.pi, upper - limit_margin)
        self._tcp = plant.GetFrameByName("right_tcp", instance)
        self._tips = [
            (plant.GetFrameByName("HandR_Thumb2_link", instance), [A.THUMB_SEGMENTS[1], 0, 0]),
            (
                plant.GetFrameByName("HandR_Pinky3_link", instance),
                [A.FINGER_SEGMENTS["Pinky"][2], 0, 0],
            ),
        ]
        self._ctx = plant.CreateDefaultContext()
        rng = np.random.default_rng(0)
        mask = np.isin(np.arange(len(self._q0)), self._arm)
        self._seeds = [self._q0] + [
            self._q0 + mask * rng.normal(0.0, 1.0, len(self._q0)) for _ in range(extra_seeds)
        ]
        joint = plant.GetJointByName("ArmR2_Sho1", instance)
        self.p_W_shoulder = joint.frame_on_child().CalcPoseInWorld(self._ctx).translation()
        self.x_nominal = self._tcp.CalcPoseInWorld(self._ctx).rotation().col(0)

    def approach(self, points, normals) -> tuple[np.ndarray, np.ndarray]:
        """Touch directions (K, 3) and feasibility (K,) for targets ``points`` / outward
        ``normals`` (K, 3), W (:meth:`ReachCone.directions`)."""
        return self.cone.directions(points, normals, self.p_W_shoulder, self.x_nominal)

    def pose(self, q_arm) -> RigidTransform:
        q = self._q0.copy()
        q[self._arm] = q_arm
        self._plant.SetPositions(self._ctx, q)
        return self._tcp.CalcPoseInWorld(self._ctx)

    def solve(
        self, p_WT, direction_W, q_seed=None, descent: float = 0.0, normal=None
    ) -> tuple[RigidTransform, np.ndarray] | None:
        plant, W = self._plant, self._plant.world_frame()
        p = np.asarray(p_WT, dtype=float)
        d = np.asarray(direction_W, dtype=float)
        fixed = np.setdiff1d(np.arange(plant.num_positions()), self._arm)
        row = (np.pi / 2 - self._max_row_tilt, np.pi / 2 + self._max_row_tilt)
        oblique = normal is not None and np.linalg.norm(np.cross(d, normal)) > np.sin(self._row_tol)
        seeds = self._seeds
        if q_seed is not None:
            first = self._q0.copy()
            first[self._arm] = q_seed
            seeds = [first] + seeds
        for seed in seeds:
            ik = InverseKinematics(plant, with_joint_limits=True)
            q, prog = ik.q(), ik.get_mutable_prog()
            prog.AddBoundingBoxConstraint(self._q0[fixed], self._q0[fixed], q[fixed])
            prog.AddBoundingBoxConstraint(self._lower, self._upper, q[self._arm])
            ik.AddPositionConstraint(self._tcp, self._part.p_GT, W, p - 1e-3, p + 1e-3)
            ik.AddAngleBetweenVectorsConstraint(self._tcp, [1, 0, 0], W, d, 0.0, self._angle_tol)
            ik.AddAngleBetweenVectorsConstraint(self._tcp, [0, 1, 0], W, [0, 0, 1], *row)
            if oblique:
                tangent = (np.pi / 2 - self._row_tol, np.pi / 2 + self._row_tol)
                ik.AddAngleBetweenVectorsConstraint(self._tcp, [0, 1, 0], W, normal, *tangent)
            if self._table is not None:
                low = [-np.inf, -np.inf, self._table + self._table_margin + descent]
                for frame, p_tip in self._tips:
                    ik.AddPositionConstraint(frame, p_tip, W, low, [np.inf] * 3)
            prog.AddQuadraticErrorCost(np.eye(len(self._arm)), self._q0[self._arm], q[self._arm])
            prog.SetInitialGuess(q, seed)
            result = Solve(prog)
            if result.is_success():
                q_arm = result.GetSolution(q)[self._arm]
                return self.pose(q_arm), q_arm
        return None


def plan_reachable_touch(
    estimate: GpisEstimate,
    obs_p,
    obs_n,
    r,
    R_WF,
    params: TouchPlanParams,
    reach: RightArmReach,
    support_z: float | None = None,
    failed_targets=(),
    viewpoint=None,
    rng: np.random.Generator | None = None,
) -> tuple:
    """:func:`plan_touch` with the right arm's reach model: candidates are touched along
    :meth:`RightArmReach.approach` (skipped where it has no direction within the cone's
    obliquity), and the best-rated ``params.max_plans`` plans are checked in rating order by
    IK of their pre-touch pose, with the thumb and pinky clear of the table all along
    ``params.max_travel``. ``viewpoint``: the camera position (W, m), so targets lie on
    the side it did not see. Returns (plan, (pre-touch TCP pose X_WG, arm q (8,)), the
    targets the IK rejected), or (None, None, ...) when no reachable target is left."""
    unreachable: list[np.ndarray] = []
    solutions: list = []

    def reachable(plan: TouchPlan) -> bool:
        descent = params.max_travel * max(0.0, -float(plan.direction[2]))
        solution = reach.solve(plan.start, plan.direction, descent=descent, normal=plan.normal)
        if solution is None:
            unreachable.append(plan.target)
            return False
        solutions.append(solution)
        return True

    plan = plan_touch(
        estimate,
        obs_p,
        obs_n,
        r,
        R_WF,
        params,
        support_z=support_z,
        failed_targets=failed_targets,
        rng=rng,
        viewpoint=viewpoint,
        approach=reach.approach,
        accept_plan=reachable,
    )
    return plan, (solutions[-1] if plan is not None else None), unreachable


def safe_waypoints(
    X_WG_now: RigidTransform,
    q_now,
    X_WG_pre: RigidTransform,
    q_above,
    reach: RightArmReach,
    part: TouchingPart,
    z_clear: float,
    steps: int = 6,
) -> list[RigidTransform]:
    """TCP waypoints from ``X_WG_now`` (arm at ``q_now``) to the pre-touch pose ``X_WG_pre``:
    up (orientation kept) until the TCP and the touching part are at least at height
    ``z_clear`` (W, m); then the poses along the straight joint-space path to ``q_above`` (an
    IK solution above the pre-touch pose; the Cartesian controller alone can get stuck at
    joint limits on large reorientations), each raised to ``z_clear``; then down to it."""

    def raised(X: RigidTransform) -> RigidTransform:
        z = min(X.translation()[2], X.multiply(part.p_GT)[2])
        return RigidTransform(X.rotation(), X.translation() + [0.0, 0.0, max(0.0, z_clear - z)])

    q_now, q_above = np.asarray(q_now, dtype=float), np.asarray(q_above, dtype=float)
    path = [raised(reach.pose(q_now + s * (q_above - q_now))) for s in np.linspace(0, 1, steps)]
    return [raised(X_WG_now)] + path[1:] + [X_WG_pre]


# ------------------------------------------------------------------------------- the system
@dataclass(frozen=True, kw_only=True)
class TouchSupervisorParams:
    """Sequencing of the S2 touches (units in comments)."""

    num_touches: int = 3  # default of the context parameter: stop after this many contacts
    # Touch planning; touch_radius is set from the touching part by the supervisor. An
    # approach of max_travel lowers the hand by max_travel · |d_z|, and the thumb and pinky
    # must clear the table all along: 12 cm (standoff + 4 cm for an estimate that bulges
    # beyond the unseen face) keeps targets 5 cm above the table reachable.
    plan: TouchPlanParams = field(default_factory=lambda: TouchPlanParams(max_travel=0.12))
    touch_speed: float = 0.03  # m/s, constant approach speed along the direction
    settle_time: float = 0.3  # s, at the pre-touch pose before arming
    arm_lead: float = 0.05  # s, armed (F0 latched) before the approach starts
    clearance: float = 0.1  # m, transit height above the visual cloud's top
    waypoint_tolerance: float = 0.01  # m, intermediate waypoint reached
    pretouch_tolerance: float = 0.003  # m (and 10 × this in rad), pre-touch pose reached
    move_timeout: float = 8.0  # s, a waypoint not reached by then: the target is unreachable
    max_attempts: int | None = None  # planned touches before giving up (3 × touches + 5)
    # Planning rounds after one whose plan.max_plans plans all failed IK (their targets
    # excluded) before giving up with "no target".
    ik_replans: int = 2
    seed: int = 0  # rng of the RND strategy and of IGEF's ties

    def __post_init__(self):
        if self.num_touches < 0:
            raise ValueError(f"num_touches: expected ≥ 0, got {self.num_touches}")
        if self.ik_replans < 0:
            raise ValueError(
                f"TouchSupervisorParams.ik_replans: expected ≥ 0, got {self.ik_replans}"
            )
        for name in ("touch_speed", "settle_time", "clearance", "waypoint_tolerance"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"TouchSupervisorParams.{name}: expected > 0, got {v!r}")


@dataclass(frozen=True)
class TouchRecord:
    """One executed approach: its plan, the measured TCP pose X_WG when armed, the measured
    centres of the fingertips (:attr:`TouchSupervisor.fingertips`) relative to the middle one
    then (K, 3), W, m (the open fingers sag), and the contact it gave (None: a miss)."""

    plan: TouchPlan
    X_WG: RigidTransform
    tip_offsets_W: np.ndarray
    contact: Contact | None = None


@dataclass(frozen=True)
class SupervisorStatus:
    """What the supervisor is doing: ``mode`` ("look", "plan", "move", "settle", "approach",
    "retreat", "done"), the current plan, all plans so far, the misses (no contact within
    ``max_travel``, or a contact farther than ``miss_distance`` from its target), the
    targets rejected as unreachable, the touches executed (:class:`TouchRecord`, one per
    approach) and ``reason`` once done."""

    mode: str = "look"
    plan: TouchPlan | None = None
    plans: tuple[TouchPlan, ...] = ()
    touches: tuple[TouchRecord, ...] = ()
    misses: int = 0
    failed_targets: tuple[np.ndarray, ...] = ()
    unreachable: tuple[np.ndarray, ...] = ()
    reason: str = ""
    # Sequencing (internal): visual cloud and camera position, TCP waypoints, mode start time,
    # contacts before the current touch.
    visual: tuple[np.ndarray, np.ndarray] | None = None
    viewpoint: np.ndarray | None = None
    waypoints: tuple[RigidTransform, ...] = ()
    t_mode: float = 0.0
    n_before: int = 0
    corrections: int = 0
    replans: int = 0  # planning rounds in a row whose plans all failed IK

    def __deepcopy__(self, memo):
        return self  # immutable


class TouchSupervisor(LeafSystem):
    """Sequences the S2 touches of the right hand on the station (see the module docstring).

    Input ports:
        visual_cloud: ``PointCloud`` in W with normals (ObjectCloudExtractor); latched once
            it holds ``min_visual_points`` points.
        X_WC: ``RigidTransform``, the head camera's pose in W; its position is latched with
            the cloud (targets face away from it).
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
        numeric [number of touches] (default ``params.num_touches``; :meth:`set_num_touches`).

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
        tcp = plant.GetFrameByName("right_tcp")
        self._tcp_body = int(tcp.body().index())
        self._tip_bodies = [int(plant.GetBodyByName(t.body).index()) for t in self._tips]
        self._tip_body = int(plant.GetBodyByName(self._part.body).index())
        self._X_BG = tcp.GetFixedPoseInBodyFrame()
        self._X_WG0 = tcp.CalcPoseInWorld(plant.CreateDefaultContext())

        self._touches = self.DeclareNumericParameter(BasicVector([float(params.num_touches)]))
        self._cloud_port = self.DeclareAbstractInputPort(
            "visual_cloud", AbstractValue.Make(PointCloud())
        )
        self._camera_port = self.DeclareAbstractInputPort(
            "X_WC", AbstractValue.Make(RigidTransform())
        )
        self._estimate_port = self.DeclareAbstractInputPort(
            "estimate", AbstractValue.Make(GpisEstimate())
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
        state.get_mutable_abstract_state(self._state).set_value(new)
        return EventStatus.Succeeded()

    def _on_look(self, context, s):
        cloud = self._cloud_port.Eval(context)
        if cloud.size() < self._min_points or not cloud.has_normals():
            return s
        visual = (np.asarray(cloud.xyzs(), float).T.copy(), np.asarray(cloud.normals(), float).T)
        viewpoint = self._camera_port.Eval(context).translation().copy()
        return replace(
            s, mode="plan", visual=visual, viewpoint=viewpoint, t_mode=context.get_time()
        )

    def _on_plan(self, context, s):
        p, touches = self._params, self.num_touches(context)
        contacts = list(self._contacts_port.Eval(context))
        estimate = self._estimate_port.Eval(context)
        if len(contacts) >= touches:
            return replace(s, mode="done", plan=None, reason="touches done")
        attempts = p.max_attempts if p.max_attempts is not None else 3 * touches + 5
        if len(s.plans) >= attempts:
            return replace(s, mode="done", plan=None, reason="out of attempts")
        if estimate.is_empty or estimate.num_contacts != len(contacts):
            return s  # the estimator has not fused the latest contact yet
        X_now = self._tcp_pose(context)
        cp, cn = contacts_to_arrays(contacts)
        rng = np.random.default_rng([p.seed, len(s.plans)])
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
        X = self._tcp_pose(context)
        angle = ex.rotation_angle(X.rotation().matrix(), X_target.rotation().matrix())
        dp = np.linalg.norm(X.translation() - X_target.translation())
        return dp < tolerance and angle < 10 * tolerance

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
