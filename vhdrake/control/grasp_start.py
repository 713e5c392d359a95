"""Where the right arm starts a grasp trajectory: the first wrist-pitch scale whose pre-grasp,
trajectory start and grasp poses its inverse kinematics reaches.

The coordinated trajectory (:meth:`~vhdrake.control.grasp_trajectory.GraspKeyPoints.
coordinated`) starts a top grasp pitched back by 25° from the grasp orientation. For grasps
near the edge of the arm's workspace (e.g. the footprint grasps of low objects, the palm low
over the table) that start pose may be out of reach although the grasp pose is not; a smaller
pitch (down to none) then still executes the grasp, with less of the wrist's sweep.

Frames: W world, G the ``right_tcp`` frame (z the approach). m, rad. No Drake systems.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform

from vhdrake.control.grasp_trajectory import GraspKeyPoints, grasp_trajectory_at
from vhdrake.control.reach import RightArmReach, backed_off


@dataclass(frozen=True)
class GraspStart:
    """A reachable start of one grasp: the pitch scale (fraction of the key points' pitch),
    the trajectory's start pose ``X_start`` and the pre-grasp ``X_pre`` behind it (W), and
    the arm's joint positions (8,) at the pre-grasp."""

    pitch_scale: float
    X_start: RigidTransform
    X_pre: RigidTransform
    q_pre: np.ndarray


def reachable_grasp_start(
    reach: RightArmReach,
    key_points: GraspKeyPoints,
    X_grasp: RigidTransform,
    q_now,
    pregrasp_distance: float,
    pitch_scales=(1.0,),
) -> GraspStart | None:
    """The first of ``pitch_scales`` (fractions in [0, 1], tried in order) for which IK reaches
    the pre-grasp (``pregrasp_distance`` m behind the trajectory's start pose) from the arm's
    positions ``q_now`` (8,), then the start pose, then the grasp pose ``X_grasp``; None when
    none does. A scale that does not change the start pose (the key points do not pitch for
    this grasp) is tried once."""
    starts: list[RigidTransform] = []
    for scale in pitch_scales:
        kp = key_points.with_pitch_scale(scale)
        X_start = grasp_trajectory_at(kp, X_grasp, 0.0).X_WD
        if any(X_start.IsExactlyEqualTo(X) for X in starts):
            continue
        starts.append(X_start)
        X_pre = backed_off(X_start, pregrasp_distance)
        q_pre = reach.solve_tcp(X_pre, q_now)
        q_start = None if q_pre is None else reach.solve_tcp(X_start, q_pre)
        if q_start is not None and reach.solve_tcp(X_grasp, q_start) is not None:
            return GraspStart(float(scale), X_start, X_pre, np.asarray(q_pre, dtype=float))
    return None
