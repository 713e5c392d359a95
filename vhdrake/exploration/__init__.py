"""Next-best-touch exploration (thesis §3.1, §3.3): pure algorithms, no Drake.

All positions are in the world frame W, metres; normals are unit **outward** normals; rotation
matrices are ``R_WF`` (fingertip frame F in W). The fingertip frame's +z axis is the
direction *away* from its sensing pad: the pad faces −z, so the fingertip is aligned with a
surface when ``R_WF[:, 2]`` equals the outward normal (Ψ4 of eq 3.67 is 1 then).

Modules, one concept each (the names below are re-exported here, so
``from vhdrake import exploration as ex; ex.choose_touch(...)`` works):

* :mod:`~vhdrake.exploration.rating` — RATEANDSELECTTARGET's ratings: :func:`igef_terms` /
  :func:`igef_rating` (Ψ1–Ψ4, eqs 3.61–3.68, Algorithm 3; tuning in :class:`IgefParams`),
  :func:`gpv_rating` (GP variance, eq 3.57), :func:`rnd_rating`, :func:`select_target`.
* :mod:`~vhdrake.exploration.candidates` — :func:`candidate_surface` (marching cubes of the
  GPIS mean at 5 mm, Algorithm 3; local box of radius R0 for IGEF, the whole estimate for
  GP-V/RND), filtered by :class:`CandidateRules`; :func:`choose_touch` is the whole
  RATEANDSELECTTARGET step.
* :mod:`~vhdrake.exploration.trajectory` — GENERATETRAJECTORY, HANDLENOCONTACT:
  :class:`BezierTrajectory` (cubic Bézier, eq 3.74, with linear extension past τ = 1 and
  slerp orientation, eq 3.84), :func:`approach_trajectory` (eq 3.83),
  :func:`recovery_trajectory` (eq 3.86); FOLLOWTRAJECTORY: :func:`follow_step` (eqs 3.2–3.4).
* :mod:`~vhdrake.exploration.termination` — §3.6.1: :func:`explored_fraction` (eqs
  3.48–3.49, harness only — it needs the ground truth) and :class:`TerminationMonitor`.
* :mod:`~vhdrake.exploration.visuo_haptic` (stage S2 touch planning on a seen object) and
  :mod:`~vhdrake.exploration.geometric_touch` are imported by name, not re-exported.

Rotation helpers (:func:`rotation_from_vector`, :func:`rotation_vector`,
:func:`rotation_angle`, :func:`align_z`) live in :mod:`vhdrake.core.rotations` and are
re-exported here for existing callers.
"""

from vhdrake.core.rotations import align_z, rotation_angle, rotation_from_vector, rotation_vector
from vhdrake.exploration.candidates import (
    CandidateRules,
    TouchChoice,
    candidate_surface,
    choose_touch,
    informative_candidates,
    valid_candidates,
)
from vhdrake.exploration.rating import (
    STRATEGIES,
    IgefParams,
    check_strategy,
    gpv_rating,
    igef_rating,
    igef_terms,
    rnd_rating,
    select_target,
)
from vhdrake.exploration.termination import TerminationMonitor, explored_fraction, explored_mask
from vhdrake.exploration.trajectory import (
    BezierTrajectory,
    approach_control_points,
    approach_trajectory,
    bezier_derivative,
    bezier_lengths,
    bezier_points,
    clear_approach_trajectory,
    follow_step,
    recovery_trajectory,
)

__all__ = [
    "STRATEGIES",
    "BezierTrajectory",
    "CandidateRules",
    "IgefParams",
    "TerminationMonitor",
    "TouchChoice",
    "align_z",
    "approach_control_points",
    "approach_trajectory",
    "bezier_derivative",
    "bezier_lengths",
    "bezier_points",
    "candidate_surface",
    "check_strategy",
    "choose_touch",
    "clear_approach_trajectory",
    "explored_fraction",
    "explored_mask",
    "follow_step",
    "gpv_rating",
    "igef_rating",
    "igef_terms",
    "informative_candidates",
    "recovery_trajectory",
    "rnd_rating",
    "rotation_angle",
    "rotation_from_vector",
    "rotation_vector",
    "select_target",
    "valid_candidates",
]
