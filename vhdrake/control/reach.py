"""Reach of ARMAR-6's right arm for touches: the cone of finger directions and the pre-touch IK.

Each touch target is approached along the finger direction closest to its inward normal
within the hand's reachable cone (:class:`ReachCone`: fingers pointing down and/or inward,
never back at the robot, not turned too far from the nominal hand orientation), so faces
turned away from the robot are touched obliquely; targets without such a direction within
the cone's obliquity are not touched. :class:`RightArmReach` checks a pre-touch pose by
inverse kinematics on its own robot-only plant, picking the hand's roll about the approach
(finger row horizontal, arm near its nominal posture and away from joint limits), and
:func:`safe_waypoints` turns the joint-space path to that solution into TCP waypoints that
pass above the object.

Frames: W world, G the ``right_tcp`` frame (x along the fingers, z out of the palm face).
Positions in m, angles in rad. No Drake systems: a plant, IK and a solver only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import MultibodyPlant
from pydrake.solvers import Solve

from vhdrake.core.rotations import rotation_angle
from vhdrake.robot import armar6 as A
from vhdrake.robot.fingertips import TouchingPart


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
    Also within ``max_turn`` rad of the finger direction of the nominal posture (the TCP
    x axis, ``x_nominal`` of :meth:`directions`).
    """

    max_up: float = -0.35  # cosine: largest d_z (d · up)
    min_out: float = 0.4  # cosine: smallest d · ô
    max_turn: float = np.deg2rad(60.0)  # rad, largest angle to the nominal finger direction
    max_obliquity: float = np.deg2rad(70.0)  # rad, largest angle between d and −normal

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
    model of :func:`~vhdrake.exploration.visuo_haptic.plan_touch` (``cone`` about the right
    shoulder). ``robot_config`` is the scenario's robot section (``posture``,
    ``joint_positions``).
    """

    def __init__(
        self,
        robot_config,
        part: TouchingPart,
        table_z: float | None = None,
        angle_tol: float = 0.02,
        max_row_tilt: float = 0.4,
        table_margin: float = 0.02,
        head_margin: float = 0.05,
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
        self._head_margin = float(head_margin)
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
        # Elbow and forearm (frame, point, collision radius m), kept above the table.
        r, z0, z1 = A.FOREARM_CAPSULE
        elbow = plant.GetFrameByName("ArmR5_Elb1_link", instance)
        forearm = plant.GetFrameByName("ArmR6_Elb2_link", instance)
        self._arm_spheres = [(elbow, [0.0, 0.0, 0.0], A.UPPER_ARM_RADIUS)] + [
            (forearm, [0.0, 0.0, z], r) for z in np.linspace(z0, z1, 4)
        ]
        # The upper arm runs from the Sho3 link's origin (the shoulder) to the elbow.
        self._shoulder = plant.GetFrameByName("ArmR4_Sho3_link", instance)
        self._elbow, self._head = elbow, plant.GetFrameByName("Neck_2_Pitch_link", instance)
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

    @property
    def touching_part(self) -> TouchingPart:
        return self._part

    @property
    def q_nominal(self) -> np.ndarray:
        """The arm's nominal joint positions (8,), rad."""
        return self._q0[self._arm].copy()

    @property
    def arm_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper arm joint positions (8,) a solution keeps to, rad."""
        return self._lower.copy(), self._upper.copy()

    def approach(self, points, normals) -> tuple[np.ndarray, np.ndarray]:
        """Touch directions (K, 3) and feasibility (K,) for targets ``points`` / outward
        ``normals`` (K, 3), W (:meth:`ReachCone.directions`)."""
        return self.cone.directions(points, normals, self.p_W_shoulder, self.x_nominal)

    def _set_arm(self, q_arm) -> None:
        """The scratch context at the nominal posture with the arm at ``q_arm`` (8,), rad."""
        q_arm = np.asarray(q_arm, dtype=float)
        if q_arm.shape != (len(self._arm),):
            raise ValueError(
                f"q_arm: expected {len(self._arm)} arm joint positions, got shape {q_arm.shape}"
            )
        q = self._q0.copy()
        q[self._arm] = q_arm
        self._plant.SetPositions(self._ctx, q)

    def pose(self, q_arm) -> RigidTransform:
        self._set_arm(q_arm)
        return self._tcp.CalcPoseInWorld(self._ctx)

    def arm_clearance(self, q_arm) -> float:
        """Height (m) of the elbow's and the forearm's collision geometry above the table at
        arm positions ``q_arm`` (8,); negative: the arm is in the table."""
        if self._table is None:
            raise ValueError("arm_clearance: this RightArmReach has no table (table_z=None)")
        self._set_arm(q_arm)
        heights = [
            frame.CalcPoseInWorld(self._ctx).multiply(np.asarray(point))[2] - radius
            for frame, point, radius in self._arm_spheres
        ]
        return float(min(heights) - self._table)

    def head_clearance(self, q_arm) -> float:
        """Distance (m) between the arm's collision capsules (upper arm and forearm) and the
        head's box (:data:`~vhdrake.robot.armar6.HEAD_BOX`, the head at the posture) at arm
        positions ``q_arm`` (8,); ≤ 0: the arm is in the head. The head turns right and looks
        down, and an arm that brushes it shakes the wrist F/T like a contact."""
        self._set_arm(q_arm)
        X_HW = self._head.CalcPoseInWorld(self._ctx).inverse()
        a = self._shoulder.CalcPoseInWorld(self._ctx).translation()
        b = self._elbow.CalcPoseInWorld(self._ctx).translation()
        s = np.linspace(0.0, 1.0, 6)[:, None]
        points = [(a + s * (b - a), A.UPPER_ARM_RADIUS)] + [
            (frame.CalcPoseInWorld(self._ctx).multiply(np.asarray(p))[None, :], r)
            for frame, p, r in self._arm_spheres[1:]
        ]
        centre, size = (np.asarray(v) for v in A.HEAD_BOX)
        gaps = []
        for p_W, radius in points:
            q = np.abs(X_HW.multiply(p_W.T).T - centre) - size / 2  # box signed distance
            d = np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
            gaps.append(d - radius)
        return float(np.concatenate(gaps).min())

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

    def solve_tcp(
        self, X_WG, q_seed=None, position_tol: float = 2e-3, angle_tol: float | None = None
    ) -> np.ndarray | None:
        """Arm joint positions (8,) that put the TCP at the full pose ``X_WG`` (a grasp: its
        position within ``position_tol`` m, its orientation within ``angle_tol`` rad, default
        the class's), within the shrunk joint limits and closest to the nominal posture;
        tried from ``q_seed`` (8,) first, then the nominal and perturbed seeds. None when
        every attempt fails. Given ``table_z``, the elbow and the forearm keep
        ``table_margin`` m above the table (the hand is not checked here: grasp candidates are
        planned with the table); the arm keeps ``head_margin`` m from the head
        (:meth:`head_clearance`, checked on each solution)."""
        X = X_WG if isinstance(X_WG, RigidTransform) else RigidTransform(np.asarray(X_WG))
        plant, W = self._plant, self._plant.world_frame()
        tol = self._angle_tol if angle_tol is None else float(angle_tol)
        fixed = np.setdiff1d(np.arange(plant.num_positions()), self._arm)
        seeds = self._seeds
        if q_seed is not None:
            first = self._q0.copy()
            first[self._arm] = q_seed
            seeds = [first] + seeds
        p = X.translation()
        for seed in seeds:
            ik = InverseKinematics(plant, with_joint_limits=True)
            q, prog = ik.q(), ik.get_mutable_prog()
            prog.AddBoundingBoxConstraint(self._q0[fixed], self._q0[fixed], q[fixed])
            prog.AddBoundingBoxConstraint(self._lower, self._upper, q[self._arm])
            ik.AddPositionConstraint(self._tcp, [0, 0, 0], W, p - position_tol, p + position_tol)
            ik.AddOrientationConstraint(self._tcp, RotationMatrix(), W, X.rotation(), tol)
            if self._table is not None:
                for frame, point, radius in self._arm_spheres:
                    low = [-np.inf, -np.inf, self._table + self._table_margin + radius]
                    ik.AddPositionConstraint(frame, point, W, low, [np.inf] * 3)
            prog.AddQuadraticErrorCost(np.eye(len(self._arm)), self._q0[self._arm], q[self._arm])
            prog.SetInitialGuess(q, seed)
            result = Solve(prog)
            if result.is_success():
                q_arm = result.GetSolution(q)[self._arm]
                if self.head_clearance(q_arm) >= self._head_margin:
                    return q_arm
        return None


def pose_reached(X_WG: RigidTransform, X_target: RigidTransform, tolerance: float) -> bool:
    """Whether the TCP pose ``X_WG`` is within ``tolerance`` m of ``X_target`` and within
    10 × ``tolerance`` rad of its orientation (the supervisors' "waypoint reached")."""
    distance, angle = pose_error(X_WG, X_target)
    return distance < tolerance and angle < 10 * tolerance


def pose_error(X_WG: RigidTransform, X_target: RigidTransform) -> tuple[float, float]:
    """(distance m, rotation angle rad) between two poses."""
    distance = float(np.linalg.norm(X_WG.translation() - X_target.translation()))
    return distance, rotation_angle(X_WG.rotation().matrix(), X_target.rotation().matrix())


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


def backed_off(X_WG: RigidTransform, distance: float) -> RigidTransform:
    """``X_WG`` moved ``distance`` m back against its approach axis (TCP z)."""
    R = X_WG.rotation()
    return RigidTransform(R, X_WG.translation() - distance * R.col(2))
