"""What the :class:`~vhdrake.systems.supervisors.grasp_supervisor.GraspSupervisor` did and is
doing: its modes (:class:`GraspMode`), one logged transition (:class:`ModeChange`) and its
state (:class:`GraspStatus`). Plain immutable data (W, m, s, N); no systems here.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform

from vhdrake.surface.estimate import GpisEstimate


class GraspMode(enum.Enum):
    """The stages of one visuo-haptic grasp, in order (S1 LOOK … S6 HOLD), and DONE."""

    LOOK = "look"  # S1: the head camera's cloud (TouchSupervisor latches it)
    TOUCH = "touch"  # S2: the TouchSupervisor's touches on the unseen back
    FUSE = "fuse"  # S3: wait for the GPIS with every contact, latch it
    PLAN = "plan"  # S4: candidates on the latched estimate's mesh (GraspPlanner)
    RATE = "rate"  # S5: scores of the candidates (GraspRating)
    FILTER = "filter"  # the best-rated candidates the right arm reaches (IK)
    APPROACH = "approach"  # up, across and down to the pre-grasp pose
    DESCEND = "descend"  # along the approach until the wrist F/T feels contact or arrives
    GRASP = "grasp"  # S6: the grasp trajectory closes the hand
    LIFT = "lift"  # the trajectory's lift
    HOLD = "hold"  # hold still, then weigh with the wrist F/T
    DONE = "done"


@dataclass(frozen=True)
class ModeChange:
    """One transition: simulated time (s), the modes left and entered, and why."""

    time: float
    left: GraspMode
    entered: GraspMode
    note: str = ""


@dataclass(frozen=True)
class GraspStatus:
    """The supervisor's state.

    ``mode`` and ``log`` (every transition); ``estimate`` the GPIS latched in FUSE (planned,
    rated and executed on); ``order`` the candidate indices by decreasing score and ``scores``
    their scores; ``chosen`` the index of the candidate being executed and ``X_grasp`` its TCP
    pose in W (moved back along the approach where the descent felt contact early),
    ``X_pre`` the pre-grasp pose, ``pitch_scale`` the fraction of the trajectory's wrist
    pitch it starts with; ``tried`` the candidates given up (unreachable by IK or by
    the arm); ``weight_N`` the weight the wrist F/T measured on the held object (N, after
    HOLD) and ``hand_closure`` the finger and thumb tendon closures then (fractions of their
    travel; None without the hand's tendon state); ``verdict`` "held", "dropped" or
    "failed" and ``reason`` once DONE.
    """

    mode: GraspMode = GraspMode.LOOK
    log: tuple[ModeChange, ...] = ()
    estimate: GpisEstimate | None = None
    order: tuple[int, ...] = ()
    scores: tuple[float, ...] = ()
    chosen: int | None = None
    X_grasp: RigidTransform | None = None
    X_pre: RigidTransform | None = None
    pitch_scale: float = 1.0
    tried: tuple[int, ...] = ()
    weight_N: float | None = None
    hand_closure: tuple[float, float] | None = None
    verdict: str = ""
    reason: str = ""

    # Sequencing (internal): mode start time, waypoints to go,
    # when the pre-grasp was reached, the force with the open hand in free space there (N,
    # sensor frame), the descent's end (the trajectory's start pose).
    t_mode: float = 0.0
    waypoints: tuple[RigidTransform, ...] = ()
    t_settle: float | None = None  # s, when the pre-grasp was reached
    F_free: np.ndarray | None = None
    X_descent: RigidTransform | None = None
    t_contact: float | None = None  # s, since when the descent's ΔF has been above threshold

    def __deepcopy__(self, memo):
        return self  # immutable

    @property
    def descent_length(self) -> float:
        """m from the pre-grasp to the descent's end."""
        return float(np.linalg.norm(self.X_descent.translation() - self.X_pre.translation()))

    def descent_pose(self, travel: float) -> RigidTransform:
        """The TCP pose ``travel`` m down the descent from the pre-grasp (along its approach)."""
        R = self.X_pre.rotation()
        return RigidTransform(R, self.X_pre.translation() + travel * R.col(2))

    def moved_grasp(self, shift: float) -> RigidTransform:
        """The grasp pose moved ``shift`` m along the descent (negative: back)."""
        u = self.X_descent.rotation().col(2)
        return RigidTransform(self.X_grasp.rotation(), self.X_grasp.translation() + shift * u)

    def durations(self, end: float) -> dict[GraspMode, float]:
        """Simulated time (s) spent in each mode entered so far, from the log (the current
        mode up to ``end`` s)."""
        out: dict[GraspMode, float] = {}
        t0 = 0.0
        for change in self.log:
            out[change.left] = out.get(change.left, 0.0) + change.time - t0
            t0 = change.time
        out[self.mode] = out.get(self.mode, 0.0) + max(end - t0, 0.0)
        return out
