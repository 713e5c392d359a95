"""ExplorationPlanner: Algorithm 2 (next-best-touch haptic exploration) as a Drake LeafSystem."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, Context, EventStatus, LeafSystem, State

from vhdrake import exploration as ex
from vhdrake.core.contact import contacts_to_arrays
from vhdrake.exploration.planner_status import PlannerStatus
from vhdrake.surface.estimate import GpisEstimate


@dataclass(frozen=True, kw_only=True)
class PlannerParams:
    """Parameters of Algorithm 2 (units in comments)."""

    v0: float = 0.08  # constant fingertip speed (eq 3.3), m/s
    kp_pos: float = 10.0  # position gain of eq 3.2, per unit τ (dT/dτ is in m)
    kp_ori: float = 2.0  # orientation gain of eq 3.4, 1/s
    delta_m: float = 0.02  # trajectory extension before a target counts as missed (Δm), m
    fingertip_radius: float = 0.005  # offset of the fingertip centre from its pad, m
    candidate_spacing: float = 0.005  # marching-cubes grid of the candidate surface, m
    global_padding: float = 0.05  # GP-V/RND candidates: contacts' box grown by this, m
    # A touch this close to an earlier contact adds no surface: the way to its target is
    # blocked (a fingertip wedged in a concave crease touches the same two spots over and
    # over). The target then counts as failed like a miss by more than Δm, and the next path
    # leaves along the two contacts' outward normals instead of back along the approach
    # (our addition), m. 0: off.
    repeat_radius: float = 0.005
    igef: ex.IgefParams = field(default_factory=ex.IgefParams)
    # Widen the Bézier (larger k, REQ 3/4) until it clears the estimated surface (our
    # addition, all strategies; see exploration.clear_approach_trajectory). False: eq 3.83.
    avoid_estimate: bool = True
    # Candidate filters added to Algorithm 2 (see exploration.CandidateRules).
    rules: ex.CandidateRules = field(default_factory=ex.CandidateRules)

    def __post_init__(self):
        for name in ("v0", "kp_pos", "kp_ori", "delta_m", "candidate_spacing", "global_padding"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"PlannerParams.{name}: expected a positive number, got {v!r}")
        for name in ("fingertip_radius", "repeat_radius"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"PlannerParams.{name}: expected a length ≥ 0 in m, got {v!r}")


def _rng(seed: int, n: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), int(n), 7])


def _repeated_contact(contacts, radius: float):
    """The earlier contact nearest the last one when it lies within ``radius`` m, else None."""
    if radius <= 0 or len(contacts) < 2:
        return None
    P, _ = contacts_to_arrays(contacts[:-1])
    d = np.linalg.norm(P - np.asarray(contacts[-1].p_W), axis=1)
    i = int(np.argmin(d))
    return contacts[i] if d[i] < radius else None


class ExplorationPlanner(LeafSystem):
    """Next-best-touch exploration of one object with a velocity-controlled fingertip.

    Algorithm 2 of the thesis, one step per ``period`` s (periodic unrestricted update):
    INITIALIZE moves straight at v0 towards ``initial_target`` (and on past it) until the first
    touch; after each touch the fingertip stops until ``estimate`` includes all touches
    (ESTIMATESURFACE is the GpisEstimator upstream), then RATEANDSELECTTARGET rates candidates
    on the estimate — ``igef``: Ψ1–Ψ4 on the marching-cubes surface within R0 of the fingertip
    (Algorithm 3; the whole padded estimate if nothing informative lies within R0); ``gpv``:
    GP variance (eq 3.57) and ``rnd``: uniformly random, both on the estimate over the
    contacts' box grown by ``global_padding`` (candidates filtered by ``rules``) —
    GENERATETRAJECTORY builds the Bézier of eq 3.83 for the fingertip centre (target +
    ``fingertip_radius`` × normal) and FOLLOWTRAJECTORY tracks it (eqs 3.2–3.4), extended past
    τ = 1 up to Δm, then HANDLENOCONTACT (eq 3.86) back to the last touch from inside. The
    planner never sees the ground truth.

    Input ports:
        X_WF: ``RigidTransform``, pose of the fingertip frame F in W (F's +z points away from
            the pad).
        contacts: ``list[Contact]`` (W, outward normals), all touches so far, in order.
        estimate: ``GpisEstimate`` (W).
        initial_target: vector (3,), m, in W (the object's centre of mass or a visual guess).
    Output ports:
        V_WF: vector (6,) [ω_WF (rad/s), v_WF (m/s)] in W, the commanded spatial velocity.
        status: ``PlannerStatus``.
    Parameters: numeric parameter [seed, strategy index into ``exploration.STRATEGIES``].
    State: one abstract value, the ``PlannerStatus``.
    """

    def __init__(
        self, params: PlannerParams | None = None, strategy: str = "igef", period: float = 0.005
    ):
        super().__init__()
        if not (np.isfinite(period) and period > 0):
            raise ValueError(f"period: expected a positive period in s, got {period}")
        self._params = params or PlannerParams()
        self._period = period
        default = float(ex.STRATEGIES.index(ex.check_strategy(strategy)))
        self._param_index = self.DeclareNumericParameter(BasicVector([0.0, default]))
        self._pose_port = self.DeclareAbstractInputPort(
            "X_WF", AbstractValue.Make(RigidTransform())
        )
        self._contacts_port = self.DeclareAbstractInputPort("contacts", AbstractValue.Make([]))
        self._estimate_port = self.DeclareAbstractInputPort(
            "estimate", AbstractValue.Make(GpisEstimate())
        )
        self._target_port = self.DeclareVectorInputPort("initial_target", 3)
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(PlannerStatus()))
        state_ticket = {self.abstract_state_ticket(self._state_index)}
        self._velocity_port = self.DeclareVectorOutputPort(
            "V_WF", 6, self._calc_velocity, prerequisites_of_calc=state_ticket
        )
        self._status_port = self.DeclareAbstractOutputPort(
            "status",
            lambda: AbstractValue.Make(PlannerStatus()),
            self._calc_status,
            prerequisites_of_calc=state_ticket,
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)

    # ------------------------------------------------------------------ ports and parameters
    def X_WF_input_port(self):
        return self._pose_port

    def contacts_input_port(self):
        return self._contacts_port

    def estimate_input_port(self):
        return self._estimate_port

    def initial_target_input_port(self):
        return self._target_port

    def V_WF_output_port(self):
        return self._velocity_port

    def status_output_port(self):
        return self._status_port

    @property
    def params(self) -> PlannerParams:
        return self._params

    def set_run(self, context: Context, seed: int, strategy: str) -> None:
        """Set the seed and the strategy (``rnd``, ``gpv``, ``igef``) in ``context``."""
        p = context.get_mutable_numeric_parameter(self._param_index)
        p.SetAtIndex(0, float(seed))
        p.SetAtIndex(1, float(ex.STRATEGIES.index(ex.check_strategy(strategy))))

    def strategy(self, context: Context) -> str:
        return ex.STRATEGIES[int(context.get_numeric_parameter(self._param_index).GetAtIndex(1))]

    # -------------------------------------------------------------------------------- update
    def _update(self, context: Context, state: State) -> EventStatus:
        s: PlannerStatus = context.get_abstract_state(self._state_index).get_value()
        X = self._pose_port.Eval(context)
        r, R = np.asarray(X.translation()), np.asarray(X.rotation().matrix())
        contacts = (
            list(self._contacts_port.Eval(context)) if self._contacts_port.HasValue(context) else []
        )
        new = self._step(context, s, r, R, contacts)
        if new is not s:
            state.get_mutable_abstract_state(self._state_index).set_value(new)
        return EventStatus.Succeeded()

    def _step(self, context, s: PlannerStatus, r, R, contacts) -> PlannerStatus:
        p = self._params
        if len(contacts) > s.handled:  # a touch: stop, remember the approach direction
            c_p = contacts[-1].p_W
            preds, failed = s.predictions, s.failed_targets
            repeat = _repeated_contact(contacts, p.repeat_radius)
            if s.mode in ("follow", "recover") and s.target is not None:
                preds = preds + ((np.asarray(s.target), np.asarray(c_p)),)
                missed = np.linalg.norm(np.asarray(s.target) - c_p) > p.delta_m
                if missed or repeat is not None:
                    failed = failed + (np.asarray(s.target),)
            v = s.V_WF[3:]
            v_n = v / np.linalg.norm(v) if np.linalg.norm(v) > 1e-12 else s.v_n
            if repeat is not None:  # wedged: leave along both contacts' outward normals
                n = np.asarray(contacts[-1].n_W) + np.asarray(repeat.n_W)
                if np.linalg.norm(n) > 1e-6:
                    v_n = -n / np.linalg.norm(n)
            return replace(
                s,
                mode="wait",
                handled=len(contacts),
                predictions=preds,
                failed_targets=failed,
                v_n=v_n,
                V_WF=np.zeros(6),
            )
        if s.mode == "init":
            if np.any(s.V_WF):  # a straight line through the target, also past it (the
                return s  # centre of a bowl or mug lies in free space)
            if not self._target_port.HasValue(context):
                raise ValueError("initial_target: input port is not connected")
            t0 = np.asarray(self._target_port.Eval(context), dtype=np.float64)
            if not np.all(np.isfinite(t0)):
                raise ValueError(f"initial_target: expected 3 finite numbers, got {t0}")
            d = t0 - r
            if np.linalg.norm(d) < 1e-9:
                raise ValueError("initial_target: coincides with the fingertip position")
            v_n = d / np.linalg.norm(d)
            return replace(s, v_n=v_n, V_WF=np.concatenate([np.zeros(3), p.v0 * v_n]))
        if s.mode == "wait":
            estimate: GpisEstimate = self._estimate_port.Eval(context)
            if estimate.gpis is None or estimate.num_contacts < s.handled:
                return s
            return self._plan(context, s, r, R, contacts, estimate)
        # follow / recover
        v, w, tau = ex.follow_step(s.trajectory, s.tau, r, R, p.v0, p.kp_pos, p.kp_ori)
        if tau > 1.0 and np.linalg.norm(r - s.trajectory.end) > p.delta_m:
            c = contacts[-1]
            direction = s.V_WF[3:] / max(np.linalg.norm(s.V_WF[3:]), 1e-12)
            traj = ex.recovery_trajectory(r, R, direction, c.p_W, c.n_W)
            v, w, tau = ex.follow_step(traj, 0.0, r, R, p.v0, p.kp_pos, p.kp_ori)
            return replace(
                s,
                mode="recover",
                trajectory=traj,
                tau=tau,
                recoveries=s.recoveries + 1,
                V_WF=np.concatenate([w, v]),
            )
        return replace(s, tau=tau, V_WF=np.concatenate([w, v]))

    def _plan(self, context, s, r, R, contacts, estimate) -> PlannerStatus:
        p = self._params
        seed = int(context.get_numeric_parameter(self._param_index).GetAtIndex(0))
        strategy = self.strategy(context)
        rng = _rng(seed, len(contacts))
        C, N = contacts_to_arrays(contacts)
        v_n = s.v_n  # direction of motion just before the touch
        box = np.array([C.min(axis=0) - p.global_padding, C.max(axis=0) + p.global_padding])
        choice = ex.choose_touch(
            strategy,
            estimate,
            C,
            N,
            r,
            R,
            v_n,
            box,
            igef=p.igef,
            rules=p.rules,
            spacing=p.candidate_spacing,
            failed_targets=s.failed_targets,
            rng=rng,
        )
        if choice is None:  # no surface at all: touch the last contact again
            choice = ex.TouchChoice(C[-1:], N[-1:], np.ones(1), 0)
        t_p, t_n, pts, ratings = choice.target, choice.normal, choice.candidates, choice.ratings
        goal = t_p + p.fingertip_radius * t_n
        if np.linalg.norm(goal - r) < 1e-6:
            goal = goal + 1e-3 * t_n
        if p.avoid_estimate:
            center = C.mean(axis=0)
            radius = float(np.max(np.linalg.norm(C - center, axis=1))) + 2 * p.delta_m
            traj = ex.clear_approach_trajectory(
                r,
                R,
                v_n,
                goal,
                t_n,
                estimate.mean,
                margin=p.fingertip_radius + 0.003,
                center=center,
                clear_radius=radius,
            )
        else:
            traj = ex.approach_trajectory(r, R, v_n, goal, t_n)
        v, w, tau = ex.follow_step(traj, 0.0, r, R, p.v0, p.kp_pos, p.kp_ori)
        return replace(
            s,
            mode="follow",
            tau=tau,
            trajectory=traj,
            target=t_p,
            target_normal=t_n,
            candidates=pts,
            ratings=ratings,
            V_WF=np.concatenate([w, v]),
        )

    # ------------------------------------------------------------------------------- outputs
    def _calc_velocity(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_abstract_state(self._state_index).get_value().V_WF)

    def _calc_status(self, context: Context, output: AbstractValue) -> None:
        output.set_value(context.get_abstract_state(self._state_index).get_value())
