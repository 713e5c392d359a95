"""ContactDetector (eq 4.8): unit behaviour, and touches on the station against geometric ones."""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from vhdrake import objects
from vhdrake.exploration.geometric_touch import geometric_touch
from vhdrake.systems.sensors.contact_detector import ContactDetector


def test_detector_alone_latches_thresholds_and_rearms():
    dut = ContactDetector(force_threshold=2.0, period=0.01)
    context = dut.CreateDefaultContext()
    bias = np.array([0.0, 0.0, -7.0, 0.1, 0.0, 0.0])  # the hand's weight: not a contact
    dut.wrench_input_port().FixValue(context, bias)
    dut.armed_input_port().FixValue(context, [0.0])
    dut.approach_direction_input_port().FixValue(context, [0.0, 0.0, -1.0])
    dut.touch_point_input_port().FixValue(context, [0.5, 0.1, 0.9])
    sim = Simulator(dut, context)
    sim.AdvanceTo(0.05)
    assert dut.contacts_output_port().Eval(context) == []
    dut.armed_input_port().FixValue(context, [1.0])  # F0 latched at the hand's weight
    sim.AdvanceTo(0.1)
    dut.wrench_input_port().FixValue(context, bias + [0, 0, 1.5, 0, 0, 0])  # below ΔF
    sim.AdvanceTo(0.15)
    assert dut.in_contact_output_port().Eval(context)[0] == 0.0
    dut.wrench_input_port().FixValue(context, bias + [0, 0, 2.5, 0, 0, 0])  # above ΔF
    sim.AdvanceTo(0.2)
    contacts = dut.contacts_output_port().Eval(context)
    assert dut.in_contact_output_port().Eval(context)[0] == 1.0
    assert len(contacts) == 1 and contacts[0].source == "wrist_ft"
    np.testing.assert_allclose(contacts[0].p_W, [0.5, 0.1, 0.9])
    np.testing.assert_allclose(contacts[0].n_W, [0, 0, 1])  # opposite to the approach
    assert 0.15 <= contacts[0].time <= 0.2
    sim.AdvanceTo(0.3)
    assert len(dut.contacts_output_port().Eval(context)) == 1  # one touch, one contact
    dut.armed_input_port().FixValue(context, [0.0])
    sim.AdvanceTo(0.35)
    assert dut.in_contact_output_port().Eval(context)[0] == 0.0
    dut.armed_input_port().FixValue(context, [1.0])  # re-armed at the loaded force
    sim.AdvanceTo(0.4)
    assert len(dut.contacts_output_port().Eval(context)) == 1


def test_detector_records_the_given_normal():
    dut = ContactDetector(force_threshold=1.0, period=0.01)
    context = dut.CreateDefaultContext()
    dut.wrench_input_port().FixValue(context, np.zeros(6))
    dut.armed_input_port().FixValue(context, [1.0])
    dut.approach_direction_input_port().FixValue(context, [0.5, 0.0, -0.866])  # oblique
    dut.normal_input_port().FixValue(context, [0.0, 0.0, 2.0])  # the estimate's, normalised
    dut.touch_point_input_port().FixValue(context, [0.5, 0.1, 0.9])
    sim = Simulator(dut, context)
    sim.AdvanceTo(0.05)
    dut.wrench_input_port().FixValue(context, [0.0, 0.0, 2.0, 0.0, 0.0, 0.0])
    sim.AdvanceTo(0.1)
    (contact,) = dut.contacts_output_port().Eval(context)
    np.testing.assert_allclose(contact.n_W, [0, 0, 1])


def test_bad_arguments():
    with pytest.raises(ValueError, match="force_threshold"):
        ContactDetector(force_threshold=0.0)
    with pytest.raises(ValueError, match="period"):
        ContactDetector(period=-1.0)


class _Descend(LeafSystem):
    """Test driver: moves the TCP target down at ``speed`` until the detector reports contact."""

    def __init__(self, X0: RigidTransform, speed: float):
        super().__init__()
        self._X0, self._speed = X0, speed
        self._flag = self.DeclareVectorInputPort("in_contact", 1)
        self._z = self.DeclareDiscreteState([0.0])
        self.DeclarePeriodicDiscreteUpdateEvent(0.002, 0.0, self._step)
        self.DeclareAbstractOutputPort(
            "X_WG_desired", lambda: AbstractValue.Make(RigidTransform()), self._calc
        )

    def _step(self, context, state):
        if self._flag.Eval(context)[0] < 0.5:
            state.get_mutable_vector().SetAtIndex(0, context.get_discrete_state(0)[0] + 0.002)

    def _calc(self, context, output):
        dz = self._speed * context.get_discrete_state(0)[0]
        output.set_value(RigidTransform(self._X0.rotation(), self._X0.translation() - [0, 0, dz]))


def test_station_touch_matches_the_geometric_touch():
    from vhdrake.station import MakeVhStation, load_scenario

    scenario = load_scenario(
        text="object:\n  name: box\n  params:\n    size: [0.06, 0.08, 0.12]\n  resting: true\n"
        "  xy: [0.551, -0.249]\ncamera:\n  enabled: false\n"
    )
    builder = DiagramBuilder()
    station = builder.AddSystem(MakeVhStation(scenario))
    plant = station.plant()
    hand = [
        b
        for b in plant.GetBodyIndices(station.info.robot_instance)
        if plant.get_body(b).name().startswith("HandR_")
    ]
    X0 = plant.GetFrameByName("right_tcp").CalcPoseInWorld(plant.CreateDefaultContext())
    detector = builder.AddSystem(ContactDetector.for_bodies(plant, hand, force_threshold=3.0))
    descend = builder.AddSystem(_Descend(X0, speed=0.05))
    builder.Connect(station.GetOutputPort("wrist_ft.wrench"), detector.wrench_input_port())
    builder.Connect(
        station.GetOutputPort("plant.contact_results"), detector.contact_results_input_port()
    )
    builder.Connect(detector.in_contact_output_port(), descend.get_input_port())
    builder.Connect(descend.get_output_port(), station.GetInputPort("arm.X_WG_desired"))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    st_ctx = station.GetMyContextFromRoot(context)
    station.GetInputPort("hand.finger_command").FixValue(st_ctx, [0.0])
    station.GetInputPort("hand.thumb_command").FixValue(st_ctx, [0.0])
    det_ctx = detector.GetMyContextFromRoot(context)
    detector.approach_direction_input_port().FixValue(det_ctx, [0.0, 0.0, -1.0])
    detector.armed_input_port().FixValue(det_ctx, [0.0])
    sim = Simulator(diagram, context)
    sim.AdvanceTo(0.2)  # settle, then arm with the hand's weight latched
    detector.armed_input_port().FixValue(det_ctx, [1.0])
    for t in np.arange(0.3, 3.0, 0.1):
        sim.AdvanceTo(t)
        if detector.contacts_output_port().Eval(det_ctx):
            break
    contacts = detector.contacts_output_port().Eval(det_ctx)
    assert len(contacts) == 1, "the descending hand was never felt touching the box"
    c = contacts[0]
    X_WO = plant.EvalBodyPoseInWorld(
        plant.GetMyContextFromRoot(context), plant.GetBodyByName("body")
    )
    box = objects.load("box", size=[0.06, 0.08, 0.12])
    # The same target by the geometric version: straight down onto the box at the touch's xy.
    geo = geometric_touch(
        box, X_WO, [c.p_W[0], c.p_W[1], 1.2], [0, 0, -1], max_travel=0.5, radius=1e-4
    )
    assert geo is not None
    assert np.linalg.norm(c.p_W - geo.p_W) < 0.005
    np.testing.assert_allclose(geo.n_W, [0, 0, 1], atol=0.02)
    np.testing.assert_allclose(c.n_W, [0, 0, 1], atol=1e-9)
