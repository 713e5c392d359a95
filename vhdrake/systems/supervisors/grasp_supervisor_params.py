"""GraspSupervisorParams: how the :class:`~vhdrake.systems.supervisors.grasp_supervisor.
GraspSupervisor` sequences one grasp (speeds, thresholds, tolerances, timeouts). Plain
immutable data, checked on construction; m, s, N, deg.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

# GraspSupervisorParams.pitch_scales: the full pitch only (the default), or full, half, none
FULL_PITCH = (1.0,)
PITCH_FALLBACK = (1.0, 0.5, 0.0)


@dataclass(frozen=True, kw_only=True)
class GraspSupervisorParams:
    """Sequencing of one grasp (units in comments)."""

    pregrasp_distance: float = 0.09  # m, pre-grasp behind the trajectory's start pose
    descend_speed: float = 0.04  # m/s, along the approach from the pre-grasp
    # m/s², the descent's acceleration and braking (a velocity step shakes the hand: the wrist
    # F/T read 3.9 N at the start of a 4 cm/s step, above contact_threshold)
    descend_accel: float = 0.1
    contact_threshold: float = 3.0  # N, ΔF of eq 4.8 while descending
    # s ΔF must stay above the threshold to count as contact (a jolt of the arm, e.g. the
    # upper arm brushing the head, read 6 N for 20 ms)
    contact_hold: float = 0.05
    # m: None: the descent ends at the trajectory's start pose (an early contact moves the
    # grasp back by the distance not travelled). A distance: it goes on through the grasp
    # pose, at most this far beyond it, until contact, and the grasp moves to where the open
    # hand felt it (or to the descent's end)
    descend_to_contact: float | None = None
    clearance: float = 0.10  # m, transit height above the estimate's top
    waypoint_tolerance: float = 0.01  # m, intermediate waypoint reached
    pregrasp_tolerance: float = 0.005  # m (and 10 × this in rad), pre-grasp reached
    settle_time: float = 0.4  # s, at the pre-grasp before F0 is taken
    move_timeout: float = 8.0  # s per waypoint: the candidate is given up
    max_ik_candidates: int = 40  # candidates tried by IK in one FILTER round
    # Top grasps only, as on the robot (§4.5.6: "filtered to leave only top grasps"): the
    # approach within top_angle of straight down. False: every candidate.
    top_only: bool = True
    top_angle: float = 60.0  # deg
    # deg: also drop grasps within this angle of straight down (None: keep them; executed,
    # they almost never lift: docs/results/label_validity.md)
    min_tilt: float | None = None
    # Fractions of the trajectory's wrist pitch (its start pose pitched back from the grasp
    # pose) tried in order until the arm reaches the start pose (default: the full pitch only;
    # PITCH_FALLBACK also tries half and none)
    pitch_scales: tuple[float, ...] = FULL_PITCH
    fuse_timeout: float = 5.0  # s for the GPIS to include every contact
    plan_timeout: float = 5.0  # s for the planner to answer
    grasp_timeout: float = 3.0  # s beyond the trajectory's duration
    hold_time: float = 2.0  # s
    min_weight: float = 1.0  # N, weight gain that counts as holding the object (0.1 kg; a
    # hand dragging on the table or pressing an object it has not lifted reads up to ~0.9 N)
    # N: a larger gain is no weight but the hand pushing on the table or the object (seen:
    # 580–770 N with a hand wedged against the table; the objects weigh up to 12 N)
    max_weight: float = 50.0
    # Tendon closure (fraction of the travel) below which a finger or the thumb is stopped by
    # something in the hand after the hold, 10 cm above the table: "held" whatever the weight
    # (light objects weigh less than min_weight). The closed empty hand reaches 1.0. None: the
    # weight alone decides.
    max_held_closure: float | None = 0.98

    def hold_verdict(self, weight: float, closure=None) -> tuple[str, str]:
        """(verdict, reason) after the hold, from the wrist F/T's gain ``weight`` (N) and the
        hand's (finger, thumb) tendon ``closure`` (fractions; None: unknown): "failed" above
        ``max_weight`` (the hand pushes on the table or the object: no weight), "held" above
        ``min_weight`` or with a digit stopped below ``max_held_closure``, else "dropped";
        "failed" also where the weight or a closure is not finite (the simulation diverged)."""
        values = [weight, *(closure or ())]
        if not np.all(np.isfinite(values)):
            return "failed", f"the simulation diverged: weight {weight} N, closure {closure}"
        if weight > self.max_weight:
            return "failed", f"wrist F/T {weight:+.0f} N: the hand pushes on something"
        if weight > self.min_weight:
            return "held", "held"
        c = self.max_held_closure
        if c is not None and closure is not None and min(closure) < c:
            return "held", f"held: the hand closed on something (closure {min(closure):.2f})"
        return "dropped", "dropped"

    def __post_init__(self):
        for f in fields(self):  # every float is a positive length, time, force or angle
            v = getattr(self, f.name)
            if f.type == "float" and not (np.isfinite(v) and v > 0):
                raise ValueError(f"GraspSupervisorParams.{f.name}: expected > 0, got {v!r}")
        d = self.descend_to_contact
        if d is not None and not (isinstance(d, int | float) and np.isfinite(d) and d >= 0):
            raise ValueError(
                f"GraspSupervisorParams.descend_to_contact: expected a distance ≥ 0 m or None, "
                f"got {d!r}"
            )
        if self.min_tilt is not None and not (0.0 < self.min_tilt < 90.0):
            msg = f"expected an angle in (0, 90) deg or None, got {self.min_tilt!r}"
            raise ValueError(f"GraspSupervisorParams.min_tilt: {msg}")
        ps = self.pitch_scales
        if not (
            isinstance(ps, tuple)
            and ps
            and all(isinstance(x, int | float) and 0.0 <= x <= 1.0 for x in ps)
        ):
            raise ValueError(
                "GraspSupervisorParams.pitch_scales: expected a non-empty tuple of fractions "
                f"in [0, 1], got {ps!r}"
            )
        c = self.max_held_closure
        if c is not None and not (isinstance(c, int | float) and 0.0 < c <= 1.0):
            raise ValueError(
                "GraspSupervisorParams.max_held_closure: expected a fraction in (0, 1] or None, "
                f"got {c!r}"
            )
        if self.max_weight <= self.min_weight:
            raise ValueError(
                f"GraspSupervisorParams.max_weight: expected more than min_weight "
                f"({self.min_weight} N), got {self.max_weight!r}"
            )
        if self.max_ik_candidates < 1:
            raise ValueError(
                f"GraspSupervisorParams.max_ik_candidates: expected ≥ 1, "
                f"got {self.max_ik_candidates!r}"
            )
