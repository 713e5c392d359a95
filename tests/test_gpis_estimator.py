"""GpisEstimator LeafSystem: port contract, refit policy, and use inside a simulated Diagram."""

import copy

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.perception import PointCloud
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantValueSource

from vhdrake.core.contact import Contact
from vhdrake.perception.object_cloud import make_point_cloud
from vhdrake.surface.estimate import GpisEstimate, GpisParams, estimate_surface
from vhdrake.surface.gpis import fibonacci_sphere
from vhdrake.systems.estimators.gpis_estimator import AddGpisEstimator, GpisEstimator

RADIUS = 0.05
CENTRE = np.array([0.6, 0.0, 0.8])


def sphere(n):
    normals = fibonacci_sphere(n)
    return CENTRE + RADIUS * normals, normals


def contacts_from(points, normals, t0=0.0):
    return [
        Contact(p_W=p, n_W=n, time=t0 + i)
        for i, (p, n) in enumerate(zip(points, normals, strict=True))
    ]


def run_update(dut, context):
    """Run the system's update once (its initialisation event shares the periodic handler)."""
    dut.ExecuteInitializationEvents(context)


def test_ports_and_empty_estimate():
    dut = GpisEstimator()
    assert dut.get_input_port(0).get_name() == "visual_cloud"
    assert dut.get_input_port(1).get_name() == "contacts"
    assert dut.get_output_port(0).get_name() == "estimate"
    context = dut.CreateDefaultContext()
    estimate = dut.estimate_output_port().Eval(context)
    assert isinstance(estimate, GpisEstimate) and estimate.is_empty
    run_update(dut, context)  # no inputs connected: still empty, no error
    assert dut.estimate_output_port().Eval(context).is_empty


def test_fuses_visual_cloud_and_contacts():
    dut = GpisEstimator(GpisParams(mesh_resolution=32))
    context = dut.CreateDefaultContext()
    p, n = sphere(60)
    visual = p[:, 2] > CENTRE[2] - 0.01  # the camera sees the top; touches cover the rest
    dut.visual_cloud_input_port().FixValue(context, make_point_cloud(p[visual], n[visual]))
    dut.contacts_input_port().FixValue(context, contacts_from(p[~visual], n[~visual]))
    run_update(dut, context)
    est = dut.estimate_output_port().Eval(context)
    assert est.status == "ok"
    assert est.num_visual == visual.sum() and est.num_contacts == (~visual).sum()
    err = np.linalg.norm(est.mesh.vertices - CENTRE, axis=1) - RADIUS
    assert np.sqrt(np.mean(err**2)) < 1e-3
    assert est.mean(CENTRE[None])[0] > 0
    v = est.variance(np.vstack([p[:3], CENTRE + [0.0, 0.0, 0.3]]))  # SE twin for thin plate
    assert v[:3].max() < 1e-3 and v[3] > 0.9


def test_refits_only_when_inputs_change_and_appends_contacts():
    dut = GpisEstimator(GpisParams(mesh_resolution=24))
    context = dut.CreateDefaultContext()
    p, n = sphere(40)
    dut.visual_cloud_input_port().FixValue(context, make_point_cloud(p[:20], n[:20]))
    contacts = contacts_from(p[20:30], n[20:30])
    dut.contacts_input_port().FixValue(context, contacts)
    run_update(dut, context)
    first = dut.estimate_output_port().Eval(context)
    run_update(dut, context)  # unchanged inputs: the very same estimate object
    assert dut.estimate_output_port().Eval(context) is first

    more = contacts + contacts_from(p[30:], n[30:], t0=100.0)
    dut.contacts_input_port().FixValue(context, more)
    run_update(dut, context)
    grown = dut.estimate_output_port().Eval(context)
    assert grown.num_contacts == 20 and grown.num_visual == 20
    cloud = make_point_cloud(p[:20], n[:20])  # PointCloud stores float32
    vp, vn = np.asarray(cloud.xyzs(), float).T, np.asarray(cloud.normals(), float).T
    full = estimate_surface(vp, vn, p[20:], n[20:], dut.params)
    q = CENTRE + np.random.default_rng(0).uniform(-0.07, 0.07, (100, 3))
    np.testing.assert_allclose(grown.mean(q), full.mean(q), atol=1e-12)
    assert first.num_contacts == 10  # the earlier snapshot is untouched

    # Between periodic updates the output lags the inputs; current_estimate does not, and
    # leaves the state as it was.
    latest = more + contacts_from(p[:5] + 0.001, n[:5], t0=200.0)
    dut.contacts_input_port().FixValue(context, latest)
    assert dut.estimate_output_port().Eval(context) is grown
    assert dut.current_estimate(context).num_contacts == 25
    assert dut.estimate_output_port().Eval(context) is grown
    dut.contacts_input_port().FixValue(context, more)
    assert dut.current_estimate(context) is grown

    # A changed cloud refits everything.
    dut.visual_cloud_input_port().FixValue(context, make_point_cloud(p[:10], n[:10]))
    run_update(dut, context)
    refit = dut.estimate_output_port().Eval(context)
    assert refit.num_visual == 10 and refit.num_contacts == 20


def test_drops_nan_points_and_rejects_cloud_without_normals():
    dut = GpisEstimator(GpisParams(mesh_resolution=24))
    context = dut.CreateDefaultContext()
    p, n = sphere(30)
    p_bad = p.copy()
    p_bad[:5] = np.nan  # invalid depth pixels
    dut.visual_cloud_input_port().FixValue(context, make_point_cloud(p_bad, n))
    run_update(dut, context)
    assert dut.estimate_output_port().Eval(context).num_visual == 25

    dut.visual_cloud_input_port().FixValue(context, make_point_cloud(p))
    with pytest.raises(ValueError, match="visual_cloud.*normals"):
        run_update(dut, context)


def test_rejects_non_contact_entries():
    dut = GpisEstimator()
    context = dut.CreateDefaultContext()
    dut.contacts_input_port().FixValue(context, [np.zeros(3)])
    with pytest.raises(ValueError, match=r"contacts\[0\]"):
        run_update(dut, context)


def test_estimate_survives_context_clone_without_copying_the_model():
    dut = GpisEstimator(GpisParams(mesh_resolution=16))
    context = dut.CreateDefaultContext()
    p, n = sphere(20)
    dut.contacts_input_port().FixValue(context, contacts_from(p, n))
    run_update(dut, context)
    clone = context.Clone()
    assert dut.estimate_output_port().Eval(clone) is dut.estimate_output_port().Eval(context)
    assert copy.deepcopy(dut.estimate_output_port().Eval(context)).gpis is not None


class _TouchSource(LeafSystem):
    """Test source: reveals one more contact every 0.1 s (like a tactile sensor would)."""

    def __init__(self, contacts):
        super().__init__()
        self._contacts = contacts
        self.DeclareAbstractOutputPort("contacts", lambda: AbstractValue.Make([]), self._calc)

    def _calc(self, context, output):
        k = min(len(self._contacts), int(context.get_time() / 0.1 + 1e-9) + 1)
        output.set_value(self._contacts[:k])


def test_in_a_diagram_with_a_simulator():
    p, n = sphere(40)
    builder = DiagramBuilder()
    cloud = builder.AddSystem(
        ConstantValueSource(AbstractValue.Make(make_point_cloud(p[:25], n[:25])))
    )
    touches = builder.AddSystem(_TouchSource(contacts_from(p[25:], n[25:])))
    estimator = AddGpisEstimator(builder, GpisParams(mesh_resolution=24), update_period=0.05)
    builder.Connect(cloud.get_output_port(), estimator.visual_cloud_input_port())
    builder.Connect(touches.get_output_port(), estimator.contacts_input_port())
    builder.ExportOutput(estimator.estimate_output_port(), "gpis_estimator.estimate")
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.Initialize()
    est0 = diagram.GetOutputPort("gpis_estimator.estimate").Eval(simulator.get_context())
    assert est0.num_visual == 25 and est0.num_contacts == 1
    simulator.AdvanceTo(0.62)
    est = diagram.GetOutputPort("gpis_estimator.estimate").Eval(simulator.get_context())
    assert est.num_contacts == 7
    err = np.linalg.norm(est.mesh.vertices - CENTRE, axis=1) - RADIUS
    assert np.sqrt(np.mean(err**2)) < 2e-3


def test_bad_update_period():
    with pytest.raises(ValueError, match="update_period"):
        GpisEstimator(update_period=0.0)


def test_empty_cloud_is_fine():
    dut = GpisEstimator()
    context = dut.CreateDefaultContext()
    dut.visual_cloud_input_port().FixValue(context, PointCloud())
    run_update(dut, context)
    assert dut.estimate_output_port().Eval(context).status == "empty"


def test_radius_factor_sets_the_thin_plate_radius():
    from scipy.spatial.distance import pdist

    p, n = sphere(40)
    params = GpisParams(radius_min=0.05, radius_factor=2.0, mesh_resolution=16)
    est = estimate_surface(np.empty((0, 3)), np.empty((0, 3)), p[:20], n[:20], params)
    assert est.gpis.kernel.scale == pytest.approx(2.0 * pdist(p[:20]).max())
    grown = est.with_contacts(p[20:], n[20:])  # a wider extent refits with the same factor
    assert grown.gpis.kernel.scale == pytest.approx(2.0 * pdist(p).max())
    floor = GpisParams(radius_min=1.0, radius_factor=2.0, mesh_resolution=16)
    est = estimate_surface(np.empty((0, 3)), np.empty((0, 3)), p, n, floor)
    assert est.gpis.kernel.scale == pytest.approx(1.0)


def test_free_space_port_enters_the_fit_and_refits_when_it_changes():
    dut = GpisEstimator(GpisParams(mesh_resolution=16))
    assert dut.get_input_port(2).get_name() == "free_space"
    context = dut.CreateDefaultContext()
    p, n = sphere(60)
    seen = p[:, 0] < CENTRE[0] + 0.01
    dut.visual_cloud_input_port().FixValue(context, make_point_cloud(p[seen], n[seen]))
    run_update(dut, context)
    q = CENTRE + [[RADIUS + 0.02, 0.0, 0.0]]
    before = dut.estimate_output_port().Eval(context).mean(q)[0]
    dut.free_space_input_port().FixValue(context, (q, np.array([0.02])))
    run_update(dut, context)
    est = dut.estimate_output_port().Eval(context)
    assert len(est.gpis.free_points) == 1 and abs(before + 0.02) > 0.01
    assert abs(est.mean(q)[0] + 0.02) < 0.005  # the fit follows the free observation
    dut.free_space_input_port().FixValue(context, "nonsense")
    with pytest.raises(ValueError, match="free_space"):
        run_update(dut, context)
