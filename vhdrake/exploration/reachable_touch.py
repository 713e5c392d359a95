"""Touch planning with an arm's reach model: :func:`plan_touch` whose plans are IK-checked.

Candidates are touched along the reach model's direction (``reach.approach``; those without
a direction within the cone's obliquity are never rated), and the best-rated plans are
checked in rating order by inverse kinematics of their pre-touch pose (``reach.solve``). The
reach model is any :class:`ReachModel`, e.g. :class:`~vhdrake.control.reach.RightArmReach`.
The caller re-plans with the rejected targets excluded when every plan offered fails. All in
W, m.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from vhdrake.exploration.visuo_haptic import TouchPlan, TouchPlanParams, plan_touch
from vhdrake.perception.free_space import DepthView
from vhdrake.surface.estimate import GpisEstimate


class ReachModel(Protocol):
    """What :func:`plan_reachable_touch` needs of an arm (W, m)."""

    def approach(self, points, normals) -> tuple[np.ndarray, np.ndarray]:
        """Touch directions (K, 3) and feasibility (K,) for targets ``points`` with outward
        ``normals`` (K, 3)."""

    def solve(self, p_WT, direction_W, descent: float = 0.0, normal=None) -> Any | None:
        """A solution (e.g. pre-touch pose and joint positions) putting the touching part at
        ``p_WT`` with the fingers along ``direction_W``, clear of the support while the hand
        is lowered by ``descent`` (m), given the target's outward ``normal``; None when
        unreachable."""


def plan_reachable_touch(
    estimate: GpisEstimate,
    obs_p,
    obs_n,
    r,
    R_WF,
    params: TouchPlanParams,
    reach: ReachModel,
    support_z: float | None = None,
    failed_targets=(),
    viewpoint=None,
    rng: np.random.Generator | None = None,
    view: DepthView | None = None,
) -> tuple:
    """:func:`plan_touch` with an arm's reach model: from observations ``obs_p`` / ``obs_n``
    (N, 3) with the touching part at ``r`` (3,) and orientation ``R_WF``
    (:func:`~vhdrake.robot.fingertips.touch_frame_rotation`), candidates are touched along
    ``reach.approach`` (skipped where it has no direction within the cone's obliquity), and
    the best-rated ``params.max_plans`` plans are checked in rating order by ``reach.solve``
    (IK of their pre-touch pose), the hand clear of the table all along
    ``params.max_travel``. ``viewpoint``: the camera position (W, m), so targets lie on the
    side it did not see; ``view``: its depth image, targets it saw as empty are skipped
    (``params.free_margin``). Returns (plan, its ``reach.solve`` solution (for
    :class:`~vhdrake.control.reach.RightArmReach`: pre-touch TCP pose X_WG, arm q (8,)), the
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
        view=view,
    )
    return plan, (solutions[-1] if plan is not None else None), unreachable
