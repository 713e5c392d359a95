"""PlannerStatus: the state of the next-best-touch exploration (Algorithm 2), plain data."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vhdrake.exploration.trajectory import BezierTrajectory


@dataclass(frozen=True)
class PlannerStatus:
    """What the planner is doing (state; immutable and shared between context clones).

    mode: "init" (INITIALIZE: straight to the initial target), "wait" (stopped on a touch,
    waiting for the estimate that includes it), "follow" (FOLLOWTRAJECTORY) or "recover"
    (following a HANDLENOCONTACT trajectory). ``trajectory`` is the current one (W, m);
    ``target`` / ``target_normal`` the selected t_p / t_n on the estimate; ``candidates`` (K, 3)
    and ``ratings`` (K,) the last rated candidates; ``predictions`` one (t_p, c_p) pair per
    touch that ended a planned action (prediction error of Table 3.5); ``recoveries`` counts
    HANDLENOCONTACT calls; ``failed_targets`` the targets a touch missed by more than Δm, or
    reached only by touching next to an earlier contact (``repeat_radius``; both skipped
    within ``taboo_radius``); ``v_n`` the unit direction of motion at the last touch;
    ``V_WF`` the commanded [ω, v].
    """

    mode: str = "init"
    handled: int = 0
    tau: float = 0.0
    trajectory: BezierTrajectory | None = None
    target: np.ndarray | None = None
    target_normal: np.ndarray | None = None
    candidates: np.ndarray = field(default_factory=lambda: np.empty((0, 3)))
    ratings: np.ndarray = field(default_factory=lambda: np.empty(0))
    predictions: tuple = ()
    recoveries: int = 0
    failed_targets: tuple = ()
    v_n: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -1.0]))
    V_WF: np.ndarray = field(default_factory=lambda: np.zeros(6))

    def __deepcopy__(self, memo):
        return self
