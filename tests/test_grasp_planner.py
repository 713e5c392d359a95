"""GraspPlanner LeafSystem: ports, planning on a GPIS estimate, replanning policy."""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource

from vhdrake.grasping.candidates import GraspCandidate, PlannerParams
from vhdrake.surface.estimate import GpisEstimate, GpisParams, estimate_surface
from vhdrake.surface.gpis import fibonacci_sphere
from vhdrake.systems.planners.grasp_planner import AddGraspPlanner, GraspPlanner

CENTRE = np.array([0.55, -0.25, 0.9])


@pytest.fixture(scope="module")
def sphere_estimate():
    n = fibonacci_sphere(60)
    return estimate_surface(
        CENTRE + 0.035 * n, n, np.zeros((0, 3)), np.zeros((0, 3)), GpisParams(mesh_resolution=24)
    )


def test_default_plans_at_least_800():
    assert PlannerParams().num_candidates >= 800


def test_ports_and_empty_estimate():
    dut = GraspPlanner(PlannerParams(num_candidates=10))
    assert dut.get_input_port(0).get_name() == "estimate"
    assert [dut.get_output_port(i).get_name() for i in range(2)] == ["candidates", "status"]
    context = dut.CreateDefaultContext()
    dut.estimate_input_port().FixValue(context, GpisEstimate())
    dut.ExecuteInitializationEvents(context)
    assert dut.candidates_output_port().Eval(context) == []
    assert dut.status_output_port().Eval(context) == "no estimate"


def test_plans_on_estimate_and_only_replans_on_change(sphere_estimate):
    dut = GraspPlanner(PlannerParams(num_candidates=24), default_seed=3)
    context = dut.CreateDefaultContext()
    dut.estimate_input_port().FixValue(context, sphere_estimate)
    dut.ExecuteInitializationEvents(context)
    cands = dut.candidates_output_port().Eval(context)
    assert dut.status_output_port().Eval(context) == "ok"
    assert len(cands) == 24 and all(isinstance(c, GraspCandidate) for c in cands)
    assert {c.planner for c in cands} <= {"surface", "skeleton"}
    for c in cands:
        # The approach axis through the grasp centre passes through the ball.
        gcp = c.X_WT[:3, 3] + c.X_WT[:3, :3] @ dut.hand.X_TG[:3, 3]
        d = CENTRE - gcp
        assert np.linalg.norm(d - np.dot(d, c.approach_W) * c.approach_W) < 0.04
        np.testing.assert_allclose(c.X_WT[:3, 2], c.approach_W)
        np.testing.assert_allclose(
            c.X_OT[:3, 3], c.X_WT[:3, 3] - sphere_estimate.mesh.center_mass, atol=2e-3
        )
        assert c.epsilon >= 0 and (c.epsilon > 0) == c.force_closure
    assert any(c.force_closure for c in cands)  # a 7 cm ball is easy to enclose
    # Same estimate again: the update does nothing and the output is unchanged.
    dut.ExecuteInitializationEvents(context)
    again = dut.candidates_output_port().Eval(context)
    assert all(a is b for a, b in zip(cands, again, strict=True))


def test_one_planner_runs_any_seed_reproducibly(sphere_estimate):
    dut = GraspPlanner(PlannerParams(num_candidates=8), default_seed=5)

    def plan(seed=None):
        ctx = dut.CreateDefaultContext()
        if seed is not None:
            dut.set_seed(ctx, seed)
        dut.estimate_input_port().FixValue(ctx, sphere_estimate)
        dut.ExecuteInitializationEvents(ctx)
        return dut.seed(ctx), np.stack([c.X_WT for c in dut.candidates_output_port().Eval(ctx)])

    (s0, default), (s5, five), (s6, six) = plan(), plan(5), plan(6)
    assert (s0, s5, s6) == (5, 5, 6)
    np.testing.assert_array_equal(default, five)
    assert not np.allclose(five, six)
    with pytest.raises(ValueError, match="seed"):
        dut.set_seed(dut.CreateDefaultContext(), -1)


def test_in_a_diagram(sphere_estimate):
    builder = DiagramBuilder()
    src = builder.AddSystem(ConstantValueSource(AbstractValue.Make(sphere_estimate)))
    planner = AddGraspPlanner(builder, PlannerParams(num_candidates=6), update_period=0.05)
    builder.Connect(src.get_output_port(), planner.estimate_input_port())
    builder.ExportOutput(planner.candidates_output_port(), "grasp_planner.candidates")
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(0.1)
    assert len(diagram.GetOutputPort("grasp_planner.candidates").Eval(sim.get_context())) == 6


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="update_period"):
        GraspPlanner(update_period=0.0)
    with pytest.raises(ValueError, match="num_candidates"):
        GraspPlanner(PlannerParams(num_candidates=0))
    with pytest.raises(ValueError, match="support_z"):
        GraspPlanner(support_z=float("nan"))
    with pytest.raises(ValueError, match="planners: expected a non-empty subset"):
        GraspPlanner(planners=("surface", "grid"))
    with pytest.raises(ValueError, match="footprint planner needs support_z"):
        GraspPlanner(planners=("footprint",))


def test_footprint_planner_in_the_system(sphere_estimate):
    """With planners=("footprint",) and the table, the system alone plans only the footprint
    family: straight down, the TCP below the ball's top."""
    table_z = CENTRE[2] - 0.035  # the ball rests on it
    dut = GraspPlanner(PlannerParams(num_candidates=12), support_z=table_z, planners=("footprint",))
    context = dut.CreateDefaultContext()
    dut.estimate_input_port().FixValue(context, sphere_estimate)
    dut.ExecuteInitializationEvents(context)
    cands = dut.candidates_output_port().Eval(context)
    assert cands and {c.planner for c in cands} == {"footprint"}
    assert dut.status_output_port().Eval(context) == "ok"
    for c in cands:
        np.testing.assert_allclose(c.X_WT[:3, 2], [0.0, 0.0, -1.0], atol=1e-9)
        assert table_z < c.X_WT[2, 3] < CENTRE[2] + 0.035


def test_table_keeps_the_planned_hands_above_it(sphere_estimate):
    table_z = CENTRE[2] - 0.035  # the ball rests on it
    dut = GraspPlanner(PlannerParams(num_candidates=12), support_z=table_z)
    context = dut.CreateDefaultContext()
    dut.estimate_input_port().FixValue(context, sphere_estimate)
    dut.ExecuteInitializationEvents(context)
    cands = dut.candidates_output_port().Eval(context)
    assert cands
    hand = dut.hand
    for c in cands:
        X_WP = c.X_WT @ np.linalg.inv(hand.X_PT)
        p, r = hand.hand_points(c.theta)
        z = (p @ X_WP[:3, :3].T + X_WP[:3, 3])[:, 2] - r
        assert z.min() > table_z - 0.01  # closed digits at most one closing step into it
        corners = hand.support_points[:8] @ X_WP[:3, :3].T + X_WP[:3, 3]
        assert corners[:, 2].min() > table_z - 1e-3
