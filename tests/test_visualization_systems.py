"""The drawing and replay systems, each built alone with its own Context."""

import numpy as np
import pytest
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform

from vhdrake.core.contact import Contact
from vhdrake.exploration.planner_status import PlannerStatus
from vhdrake.surface.estimate import GpisEstimate, GpisParams, estimate_surface
from vhdrake.surface.gpis import fibonacci_sphere
from vhdrake.systems.sensors.contact_replay import ContactReplay
from vhdrake.systems.visualizers.exploration_meshcat_visualizer import ExplorationMeshcatVisualizer
from vhdrake.systems.visualizers.gpis_meshcat_visualizer import GpisMeshcatVisualizer


@pytest.fixture(scope="module")
def meshcat():
    return Meshcat()


def contacts(n):
    normals = fibonacci_sphere(n)
    return [Contact(p_W=0.05 * m, n_W=m, time=0.1 * i) for i, m in enumerate(normals)]


def test_contact_replay_outputs_the_prefix_up_to_now():
    dut = ContactReplay(contacts(5)[::-1])  # given out of order: replayed by time
    context = dut.CreateDefaultContext()
    assert len(dut.contacts_output_port().Eval(context)) == 1  # the touch at t = 0
    context.SetTime(0.25)
    out = dut.contacts_output_port().Eval(context)
    assert [c.time for c in out] == pytest.approx([0.0, 0.1, 0.2])
    context.SetTime(10.0)
    assert len(dut.contacts_output_port().Eval(context)) == 5
    with pytest.raises(ValueError, match=r"contacts\[1\]"):
        ContactReplay([contacts(1)[0], "not a contact"])


def test_gpis_visualizer_draws_mesh_and_observations(meshcat):
    dut = GpisMeshcatVisualizer(meshcat, "/test/gpis")
    context = dut.CreateDefaultContext()
    dut.estimate_input_port().FixValue(context, GpisEstimate())
    dut.ForcedPublish(context)  # an empty estimate draws nothing and does not fail
    assert not meshcat.HasPath("/test/gpis/mesh")
    c = contacts(20)
    p = np.array([x.p_W for x in c])
    n = np.array([x.n_W for x in c])
    est = estimate_surface(p, n, np.empty((0, 3)), np.empty((0, 3)), GpisParams(mesh_resolution=16))
    dut.estimate_input_port().FixValue(context, est)
    dut.ForcedPublish(context)
    assert meshcat.HasPath("/test/gpis/mesh")
    assert meshcat.HasPath("/test/gpis/observations/box_19")


def test_exploration_visualizer_draws_fingertip_and_contacts(meshcat):
    dut = ExplorationMeshcatVisualizer(meshcat, "/test/exploration")
    context = dut.CreateDefaultContext()
    dut.X_WF_input_port().FixValue(context, RigidTransform([0.1, 0.0, 0.0]))
    dut.contacts_input_port().FixValue(context, contacts(3))
    dut.status_input_port().FixValue(context, PlannerStatus())
    dut.ForcedPublish(context)
    assert meshcat.HasPath("/test/exploration/fingertip")
    assert meshcat.HasPath("/test/exploration/contacts/box_2")
    assert not meshcat.HasPath("/test/exploration/plan")  # no trajectory planned yet
