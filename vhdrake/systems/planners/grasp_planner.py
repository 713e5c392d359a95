"""GraspPlanner: grasp candidates on the GPIS surface estimate as a Drake LeafSystem (S4)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Context, DiagramBuilder, EventStatus, LeafSystem, State

from vhdrake.grasping.candidates import (
    DEFAULT_PLANNERS,
    PLANNERS,
    GraspCandidate,
    PlannerParams,
    plan_candidates,
)
from vhdrake.grasping.hand import HandModel
from vhdrake.grasping.support import SupportPlane
from vhdrake.surface.estimate import GpisEstimate
from vhdrake.systems import seed_parameter


@dataclass(frozen=True)
class _PlanRecord:
    """The candidates and the estimate they were planned on (state; immutable)."""

    estimate: GpisEstimate | None
    candidates: tuple[GraspCandidate, ...]
    status: str

    def __deepcopy__(self, memo):
        return self


class GraspPlanner(LeafSystem):
    """Plans grasp candidates for the ARMAR-6 right hand on the GPIS estimate's mesh.

    Input ports:
        estimate: ``GpisEstimate`` (mesh in W, m), e.g. from ``GpisEstimator``.
    Output ports:
        candidates: ``list[GraspCandidate]`` (TCP poses X_WT in W; X_OT in the estimate's
            centre frame, world-aligned), ``params.num_candidates`` of them (default 800) from
            the surface- and skeleton-based planners, each with the planner's ε.
        status: ``str`` — "ok", "no estimate", "no mesh: ...", or "no candidates".
    Parameters:
        numeric parameter ``seed`` (one value, see :meth:`set_seed`).
    State:
        one abstract value: the candidates and the estimate they belong to.

    A periodic unrestricted update (``update_period`` s, and once at initialisation) replans
    when the estimate object changed (estimates are immutable snapshots, so identity is the
    test); an unchanged estimate costs nothing. The random generator is seeded from the seed
    parameter (``default_seed``; :meth:`set_seed` changes it) and the estimate's observation
    counts, so a Context determines the run and one planner runs any seed. ``support_z``:
    the table top's height (m, W), an obstacle for the hand (None: no table). ``planners``:
    which families plan (``candidates.PLANNERS``; ``"footprint"`` needs ``support_z``).
    """

    def __init__(
        self,
        params: PlannerParams | None = None,
        hand: HandModel | None = None,
        update_period: float = 0.1,
        default_seed: int = 0,
        support_z: float | None = None,
        planners: tuple[str, ...] = DEFAULT_PLANNERS,
    ):
        super().__init__()
        planners = tuple(planners)
        if not planners or set(planners) - set(PLANNERS):
            raise ValueError(f"planners: expected a non-empty subset of {PLANNERS}, got {planners}")
        if "footprint" in planners and support_z is None:
            raise ValueError("planners: the footprint planner needs support_z (the table top)")
        self._planners = planners
        if not (np.isfinite(update_period) and update_period > 0):
            raise ValueError(f"update_period: expected a positive period in s, got {update_period}")
        self._params = params or PlannerParams()
        if self._params.num_candidates < 1:
            raise ValueError(
                f"params.num_candidates: expected ≥ 1, got {self._params.num_candidates}"
            )
        self._hand = hand or HandModel()
        if support_z is not None and not np.isfinite(support_z):
            raise ValueError(
                f"support_z: expected a table height in m (W) or None, got {support_z}"
            )
        self._support = None if support_z is None else SupportPlane.table(float(support_z))
        self._seed_index = seed_parameter.declare_seed_parameter(self, default_seed)
        self._estimate_port = self.DeclareAbstractInputPort(
            "estimate", AbstractValue.Make(GpisEstimate())
        )
        empty = _PlanRecord(None, (), "no estimate")
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(empty))
        ticket = {self.abstract_state_ticket(self._state_index)}
        self._candidates_port = self.DeclareAbstractOutputPort(
            "candidates",
            lambda: AbstractValue.Make([]),
            self._calc_candidates,
            prerequisites_of_calc=ticket,
        )
        self._status_port = self.DeclareAbstractOutputPort(
            "status",
            lambda: AbstractValue.Make(""),
            self._calc_status,
            prerequisites_of_calc=ticket,
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(update_period, 0.0, self._update)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._update)

    def estimate_input_port(self):
        return self._estimate_port

    def candidates_output_port(self):
        return self._candidates_port

    def status_output_port(self):
        return self._status_port

    def set_seed(self, context: Context, seed: int) -> None:
        """Sets the planner's seed (a non-negative integer) in this system's ``context``."""
        seed_parameter.set_seed(context, self._seed_index, seed)

    def seed(self, context: Context) -> int:
        """The planner's seed in this system's ``context``."""
        return seed_parameter.get_seed(context, self._seed_index)

    @property
    def params(self) -> PlannerParams:
        return self._params

    @property
    def hand(self) -> HandModel:
        return self._hand

    def _update(self, context: Context, state: State) -> EventStatus:
        record: _PlanRecord = context.get_abstract_state(self._state_index).get_value()
        est = self._estimate_port.Eval(context) if self._estimate_port.HasValue(context) else None
        if est is not None and not isinstance(est, GpisEstimate):
            raise ValueError(f"estimate: expected a GpisEstimate, got {type(est).__name__}")
        if est is record.estimate:
            return EventStatus.DidNothing()
        if est is None or est.is_empty:
            new = _PlanRecord(est, (), "no estimate")
        elif est.mesh is None:
            new = _PlanRecord(est, (), est.status)
        else:
            rng = np.random.default_rng([self.seed(context), est.num_visual, est.num_contacts])
            cands = plan_candidates(
                est.mesh,
                self._params,
                self._hand,
                rng,
                planners=self._planners,
                support=self._support,
            )
            new = _PlanRecord(est, tuple(cands), "ok" if cands else "no candidates")
        state.get_mutable_abstract_state(self._state_index).set_value(new)
        return EventStatus.Succeeded()

    def _calc_candidates(self, context: Context, output: AbstractValue) -> None:
        output.set_value(list(context.get_abstract_state(self._state_index).get_value().candidates))

    def _calc_status(self, context: Context, output: AbstractValue) -> None:
        output.set_value(context.get_abstract_state(self._state_index).get_value().status)


def AddGraspPlanner(
    builder: DiagramBuilder,
    params: PlannerParams | None = None,
    hand: HandModel | None = None,
    update_period: float = 0.1,
    default_seed: int = 0,
    name: str = "grasp_planner",
    support_z: float | None = None,
    planners: tuple[str, ...] = DEFAULT_PLANNERS,
) -> GraspPlanner:
    """Adds a named :class:`GraspPlanner` to ``builder``."""
    planner = builder.AddSystem(
        GraspPlanner(
            params, hand, update_period, default_seed, support_z=support_z, planners=planners
        )
    )
    planner.set_name(name)
    return planner
