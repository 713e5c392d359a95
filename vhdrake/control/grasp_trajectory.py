"""Grasp execution as one coordinated motion of fingers, thumb and wrist (thesis §4.5.4–4.5.5,
Fig 4.20), and the naive close for the ablation. Pure NumPy plus RigidTransform; no systems.

A trajectory is a table of key points (:class:`GraspKeyPoints`) relative to the start of the
grasp, then a lift. Between key points everything is linear in time; before the first key point
the values of the first hold, after the last those of the last.

Frames: W world; G the planned grasp pose of the ``right_tcp`` frame (x along the fingers,
z out of the palm face = the approach direction, y = z × x), ``X_WG``; D the desired TCP pose.

Conventions (all chosen so that the pose at the last key point is exactly ``X_WG``, where the
candidate was rated):

* ``advance``: distance travelled along the approach since the start, m. At time t the TCP
  is ``advance[-1] − advance(t)`` back along the (pitched) approach axis from the grasp pose.
* ``pitch``: wrist pitch travelled since the start, rad, a rotation about **−y_G** through the
  ``pivot`` (default the grasp centre, the TCP origin of X_WG; :data:`WRIST_IN_TCP` turns
  about the wrist instead): positive pitch turns x_G (the fingers) towards
  +z_G, the sense in which the fingers close, so the fingertips sweep in behind/under the
  object while they close. The thesis pitches the wrist by ~25° during closing; here that
  rotation is applied on the way in, i.e. the hand starts pitched back by the remaining
  ``pitch[-1] − pitch(t)`` and arrives at the grasp orientation:

      X_WD(t) = T_lift(t) · X_WG · T(c) · R_y(pitch[-1] − pitch(t)) · T(−c)
                · T_z(−(advance[-1] − advance(t)))

  with c the pivot in G, R_y a rotation about y_G, T_z a translation along z_G and T_lift a
  translation along world +z by ``lift_height · clip((t − times[-1]) / lift_duration, 0, 1)``.
* ``finger`` / ``thumb``: tendon commands of the finger and thumb motors, 0 (open) – 1 (closed)
  (the "tendon %" of Fig 4.20 as a fraction; :mod:`vhdrake.control.tendon`).

Times in s, lengths in m, angles in rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

__all__ = [
    "COORDINATED_KEY_POINTS",
    "NAIVE_KEY_POINTS",
    "GraspKeyPoints",
    "GraspTrajectorySample",
    "grasp_trajectory_at",
]

_KEY_FIELDS = ("times", "finger", "thumb", "advance", "pitch")
# The right wrist (palm frame origin, the F/T flange) in the right_tcp frame of ARMAR-6, m.
WRIST_IN_TCP = (-0.14, 0.005, -0.06)
_NAIVE_RAMP = 0.05  # s, the naive close's step from open to closed


def _float_tuple(name: str, value) -> tuple[float, ...]:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as e:
        raise ValueError(f"GraspKeyPoints.{name}: expected numbers, got {value!r}") from e
    if arr.size == 0 or not np.all(np.isfinite(arr)):
        raise ValueError(f"GraspKeyPoints.{name}: expected finite numbers, got {value!r}")
    return tuple(float(x) for x in arr)


@dataclass(frozen=True, kw_only=True)
class GraspKeyPoints:
    """Key points of a grasp trajectory (see the module docstring for the conventions).

    All five tuples have one entry per key point.
    """

    times: tuple[float, ...]  # s since the start; times[0] = 0, strictly increasing
    finger: tuple[float, ...]  # finger tendon command, 0 (open) – 1 (closed)
    thumb: tuple[float, ...]  # thumb tendon command, 0 (open) – 1 (closed)
    advance: tuple[float, ...]  # m travelled along the approach since the start
    pitch: tuple[float, ...]  # rad of wrist pitch (about −y_G) travelled since the start
    lift_height: float = 0.10  # m along world +z after the last key point
    lift_duration: float = 1.0  # s, the lift is linear in time
    pivot: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m in G, the point the pitch turns about
    # The pitch applies to top grasps only (approach within this angle of straight down, rad;
    # the robot's grasps of §4.5.6); other grasps keep their orientation (None: every grasp).
    # Measured on the station: a side grasp of a cylinder that lifts without the pitch pushes
    # the cylinder away with it.
    pitch_cone: float | None = math.radians(60.0)

    def __post_init__(self):
        values = {name: _float_tuple(name, getattr(self, name)) for name in _KEY_FIELDS}
        n = len(values["times"])
        for name, v in values.items():
            if len(v) != n:
                raise ValueError(
                    f"GraspKeyPoints.{name}: expected {n} values (one per key point as in "
                    f"times), got {len(v)}"
                )
        times = np.array(values["times"])
        if times[0] != 0.0:
            raise ValueError(f"GraspKeyPoints.times: expected times[0] = 0 s, got {times[0]}")
        if np.any(np.diff(times) <= 0.0):
            raise ValueError(f"GraspKeyPoints.times: expected strictly increasing, got {times}")
        for name in ("finger", "thumb"):
            v = np.array(values[name])
            if np.any((v < 0.0) | (v > 1.0)):
                raise ValueError(
                    f"GraspKeyPoints.{name}: expected tendon commands in [0, 1], got {v}"
                )
        if not (math.isfinite(self.lift_height) and self.lift_height >= 0.0):
            raise ValueError(
                f"GraspKeyPoints.lift_height: expected a finite height ≥ 0 m, "
                f"got {self.lift_height!r}"
            )
        if not (math.isfinite(self.lift_duration) and self.lift_duration > 0.0):
            raise ValueError(
                f"GraspKeyPoints.lift_duration: expected a finite duration > 0 s, "
                f"got {self.lift_duration!r}"
            )
        if self.pitch_cone is not None and not (0.0 < self.pitch_cone <= math.pi):
            raise ValueError(
                f"GraspKeyPoints.pitch_cone: expected an angle in (0, π] rad or None, "
                f"got {self.pitch_cone!r}"
            )
        pivot = _float_tuple("pivot", self.pivot)
        if len(pivot) != 3:
            raise ValueError(f"GraspKeyPoints.pivot: expected 3 coordinates in m, got {pivot}")
        for name, v in values.items():
            object.__setattr__(self, name, v)
        object.__setattr__(self, "pivot", pivot)
        object.__setattr__(self, "lift_height", float(self.lift_height))
        object.__setattr__(self, "lift_duration", float(self.lift_duration))

    @classmethod
    def coordinated(
        cls, *, lift_height: float = 0.10, lift_duration: float = 1.0, preshape=None
    ) -> GraspKeyPoints:
        """The thesis' coordinated grasp (Fig 4.20): ten key points 0.5 s apart; the fingers
        close towards 50 % by 4 s while the thumb stays at 20 %; between 3 and 4 s the hand
        advances 4 cm along the approach (our choice of magnitude) and the wrist pitches by
        25°; at 4.5 s fingers and thumb are commanded closed; then the lift. The 25° pitch
        needs that much wrist range beyond the grasp pose's. ``preshape``: optional (finger,
        thumb) tendon fractions of the candidate's pre-shape
        (``GraspCandidate.preshape_tendon``), a lower bound on the commands: the hand never
        opens below the pre-shape the candidate was rated with."""
        return cls(
            times=tuple(0.5 * k for k in range(10)),
            finger=(0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 1.0),
            thumb=(0.0, 0.1, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 1.0),
            advance=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.02, 0.04, 0.04),
            pitch=tuple(np.radians([0, 0, 0, 0, 0, 0, 0, 12.5, 25, 25])),
            lift_height=lift_height,
            lift_duration=lift_duration,
        ).with_preshape(preshape)

    @classmethod
    def naive(
        cls,
        *,
        lift_height: float = 0.10,
        lift_duration: float = 1.0,
        close_time: float = 1.5,
        preshape=None,
    ) -> GraspKeyPoints:
        """The ablation's naive close: at the grasp pose (no advance, no pitch), fingers and
        thumb commanded closed at once, held until ``close_time`` s (closed), then the lift.
        The step is a 50 ms ramp from open (or ``preshape``, as in :meth:`coordinated`) so
        that the trajectory at t = 0, which a controller outputs before the start, still
        holds the hand open; the motors' slew limits the closing far more."""
        if not (math.isfinite(close_time) and close_time > _NAIVE_RAMP):
            raise ValueError(
                f"close_time: expected a finite time > {_NAIVE_RAMP} s, got {close_time!r}"
            )
        return cls(
            times=(0.0, _NAIVE_RAMP, close_time),
            finger=(0.0, 1.0, 1.0),
            thumb=(0.0, 1.0, 1.0),
            advance=(0.0, 0.0, 0.0),
            pitch=(0.0, 0.0, 0.0),
            lift_height=lift_height,
            lift_duration=lift_duration,
        ).with_preshape(preshape)

    def with_preshape(self, preshape) -> GraspKeyPoints:
        """These key points with the finger and thumb commands raised to at least
        ``preshape`` = (finger, thumb) tendon fractions in [0, 1] (a candidate's
        ``preshape_tendon``); None: unchanged."""
        if preshape is None:
            return self
        pre = np.asarray(preshape, dtype=float).reshape(-1)
        if pre.shape != (2,) or not np.all((pre >= 0.0) & (pre <= 1.0)):
            raise ValueError(
                f"preshape: expected tendon fractions (fingers, thumb) in [0, 1], got {preshape!r}"
            )
        return replace(
            self,
            finger=tuple(np.maximum(self.finger, pre[0])),
            thumb=tuple(np.maximum(self.thumb, pre[1])),
        )

    def with_pitch_scale(self, scale: float) -> GraspKeyPoints:
        """These key points with the wrist pitch scaled by ``scale`` in [0, 1] (0: no pitch,
        the hand keeps the grasp orientation on the way in; 1: unchanged). The supervisor
        scales it down where the arm cannot reach the fully pitched start pose."""
        if not (isinstance(scale, int | float) and 0.0 <= scale <= 1.0):
            raise ValueError(f"pitch scale: expected a fraction in [0, 1], got {scale!r}")
        if scale == 1.0:
            return self
        return replace(self, pitch=tuple(scale * x for x in self.pitch))

    @property
    def num_key_points(self) -> int:
        return len(self.times)

    @property
    def closing_end(self) -> float:
        """s, time of the last key point: the hand is closed at the grasp pose, the lift
        starts."""
        return self.times[-1]

    @property
    def lift_end(self) -> float:
        """s, time the lift ends: the trajectory's total duration."""
        return self.times[-1] + self.lift_duration

    @property
    def duration(self) -> float:
        """s, total duration (= :attr:`lift_end`)."""
        return self.lift_end

    @property
    def advance_total(self) -> float:
        """m, the start pose's back-off along the approach from the grasp pose."""
        return self.advance[-1] - self.advance[0]

    def pitches(self, X_WG) -> bool:
        """Whether the wrist pitches for the grasp ``X_WG``: its approach (z_G) lies within
        ``pitch_cone`` of straight down (always when ``pitch_cone`` is None)."""
        if self.pitch_cone is None:
            return True
        down = -float(_as_pose(X_WG).rotation().col(2)[2])
        return down >= math.cos(self.pitch_cone) - 1e-12

    @property
    def pitch_total(self) -> float:
        """rad, the start pose's pitch back (about +y_G) from the grasp orientation."""
        return self.pitch[-1] - self.pitch[0]


COORDINATED_KEY_POINTS = GraspKeyPoints.coordinated()
NAIVE_KEY_POINTS = GraspKeyPoints.naive()


@dataclass(frozen=True)
class GraspTrajectorySample:
    """The trajectory at one time: desired TCP pose ``X_WD`` in W, finger and thumb tendon
    commands in [0, 1]."""

    X_WD: RigidTransform
    finger_command: float
    thumb_command: float


def _as_pose(X_WG) -> RigidTransform:
    if isinstance(X_WG, RigidTransform):
        return X_WG
    X = np.asarray(X_WG, dtype=float)
    if X.shape != (4, 4) or not np.all(np.isfinite(X)):
        raise ValueError(f"X_WG: expected a RigidTransform or a finite 4x4 matrix, got {X_WG!r}")
    R = X[:3, :3]
    if (
        not np.allclose(X[3], [0.0, 0.0, 0.0, 1.0])
        or not np.allclose(R.T @ R, np.eye(3), atol=1e-6)
        or np.linalg.det(R) <= 0.0
    ):
        raise ValueError("X_WG: expected a rigid transform (rotation block orthonormal, det +1)")
    return RigidTransform(RotationMatrix(R), X[:3, 3])


def grasp_trajectory_at(key_points: GraspKeyPoints, X_WG, t: float) -> GraspTrajectorySample:
    """The trajectory of ``key_points`` for the grasp TCP pose ``X_WG`` (RigidTransform or 4x4,
    ``right_tcp`` in W) at time ``t`` (s since the start; t < 0 gives the start): desired TCP
    pose and tendon commands (module docstring for the formula). Continuous in t; equal to
    ``X_WG`` at ``key_points.closing_end``; lifted by ``lift_height`` from ``lift_end`` on."""
    if not math.isfinite(t):
        raise ValueError(f"t: expected a finite time in s, got {t!r}")
    X_WG = _as_pose(X_WG)
    kp = key_points
    s = min(max(float(t), 0.0), kp.closing_end)
    finger = float(np.interp(s, kp.times, kp.finger))
    thumb = float(np.interp(s, kp.times, kp.thumb))
    back = kp.advance[-1] - float(np.interp(s, kp.times, kp.advance))
    pitch_back = kp.pitch[-1] - float(np.interp(s, kp.times, kp.pitch))
    if not kp.pitches(X_WG):
        pitch_back = 0.0
    lift = kp.lift_height * min(max((float(t) - kp.closing_end) / kp.lift_duration, 0.0), 1.0)
    c = np.array(kp.pivot)
    R = RotationMatrix.MakeYRotation(pitch_back)
    X_GD = RigidTransform(R, c - R.multiply(c)).multiply(RigidTransform([0.0, 0.0, -back]))
    # At the grasp pose exactly X_WG (no round-off from an identity product).
    X_WD = X_WG.multiply(X_GD) if (back != 0.0 or pitch_back != 0.0) else RigidTransform(X_WG)
    if lift > 0.0:
        X_WD = RigidTransform([0.0, 0.0, lift]).multiply(X_WD)
    return GraspTrajectorySample(X_WD=X_WD, finger_command=finger, thumb_command=thumb)
