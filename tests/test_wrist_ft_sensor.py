"""WristForceTorqueSensor: unit contract and a static hand reading its weight."""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph,
    DiscreteContactApproximation,
    MultibodyPlant,
)
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from vhdrake.robot import armar6 as A
from vhdrake.robot.hand_contact import hand_bodies
from vhdrake.systems.sensors.wrist_ft_sensor import (
    FORCE,
    TORQUE,
    AddWristForceTorqueSensor,
    WristForceTorqueSensor,
)


def finalized_armar(time_step=0.0):
    plant = MultibodyPlant(time_step)
    inst = A.add_armar6(plant)
    plant.Finalize()
    return plant, inst


def test_unit_contract_and_sign():
    plant, inst = finalized_armar()
    weld = plant.GetJointByName(A.weld_joint_name("right"), inst)
    S = plant.GetFrameByName("right_wrist_ft_sensor", inst)
    dut = WristForceTorqueSensor(plant, weld, S, bias=[1, 0, 0, 0, 0, 0.5])
    ctx = dut.CreateDefaultContext()
    forces = [SpatialForce() for _ in range(plant.num_joints())]
    forces[int(weld.index())] = SpatialForce(tau=[0.1, 0.2, 0.3], f=[4.0, 5.0, 6.0])
    dut.reaction_forces_input_port().FixValue(ctx, AbstractValue.Make(forces))
    w = dut.wrench_output_port().Eval(ctx)
    assert w[FORCE] == pytest.approx([-4.0 + 1.0, -5.0, -6.0])
    assert w[TORQUE] == pytest.approx([-0.1, -0.2, -0.3 + 0.5])


def test_sensor_frame_shift_and_noise_reproducible():
    plant, inst = finalized_armar()
    weld = plant.GetJointByName(A.weld_joint_name("right"), inst)
    tcp = plant.GetFrameByName("right_tcp", inst)  # on the palm, offset from the flange
    dut = WristForceTorqueSensor(plant, weld, tcp)
    ctx = dut.CreateDefaultContext()
    forces = [SpatialForce() for _ in range(plant.num_joints())]
    F = SpatialForce(tau=[0.0, 0.0, 0.0], f=[0.0, 0.0, 10.0])
    forces[int(weld.index())] = F
    dut.reaction_forces_input_port().FixValue(ctx, AbstractValue.Make(forces))
    w = dut.wrench_output_port().Eval(ctx)
    X_JS = tcp.CalcPose(plant.CreateDefaultContext(), weld.frame_on_child())
    expected = F.Shift(X_JS.translation())
    R_SJ = X_JS.rotation().inverse()
    assert w[FORCE] == pytest.approx(-(R_SJ @ expected.translational()), abs=1e-9)
    assert w[TORQUE] == pytest.approx(-(R_SJ @ expected.rotational()), abs=1e-9)
    assert np.linalg.norm(w[TORQUE]) > 0.1  # the shift matters here

    noisy = WristForceTorqueSensor(plant, weld, noise_std=0.5, default_seed=3)
    nctx = noisy.CreateDefaultContext()
    noisy.reaction_forces_input_port().FixValue(nctx, AbstractValue.Make(forces))
    a = noisy.wrench_output_port().Eval(nctx).copy()
    nctx.SetTime(0.0)
    b = noisy.wrench_output_port().Eval(nctx).copy()
    nctx.SetTime(0.01)
    c = noisy.wrench_output_port().Eval(nctx).copy()
    assert np.array_equal(a, b) and not np.allclose(a, c)
    # The seed is a parameter of the context: another seed, other noise; back, the same.
    assert noisy.seed(nctx) == 3
    noisy.set_seed(nctx, 4)
    d = noisy.wrench_output_port().Eval(nctx).copy()
    assert not np.allclose(c, d)
    noisy.set_seed(nctx, 3)
    assert np.array_equal(noisy.wrench_output_port().Eval(nctx), c)
    with pytest.raises(ValueError, match="seed"):
        noisy.set_seed(nctx, -1)


def test_bad_arguments_raise():
    plant, inst = finalized_armar()
    weld = plant.GetJointByName(A.weld_joint_name("right"), inst)
    elbow = plant.GetJointByName("ArmR5_Elb1", inst)
    with pytest.raises(ValueError, match="weld"):
        WristForceTorqueSensor(plant, elbow)
    with pytest.raises(ValueError, match="sensor_frame"):
        WristForceTorqueSensor(plant, weld, plant.GetFrameByName("head_camera", inst))
    with pytest.raises(ValueError, match="noise_std"):
        WristForceTorqueSensor(plant, weld, noise_std=-1.0)


def test_static_hand_reads_its_weight():
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 1e-3)
    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap)
    inst = A.add_armar6(plant)
    plant.Finalize()
    weld = plant.GetJointByName(A.weld_joint_name("right"), inst)
    S = plant.GetFrameByName("right_wrist_ft_sensor", inst)
    sensor = AddWristForceTorqueSensor(builder, plant, weld, S)
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    pctx = plant.GetMyMutableContextFromRoot(ctx)
    for j in plant.GetJointIndices(inst):
        joint = plant.get_joint(j)
        if joint.num_velocities() > 0:
            joint.Lock(pctx)
    sim.AdvanceTo(0.01)
    w = sensor.wrench_output_port().Eval(sensor.GetMyContextFromRoot(ctx))
    # Mass of everything outboard of the weld: palm and digits.
    hand = hand_bodies(plant, inst)
    assert len(hand) == 1 + 12 + 2
    m = sum(plant.get_body(b).get_mass(pctx) for b in hand)
    assert 0.6 < m < 1.5
    X_WS = S.CalcPoseInWorld(pctx)
    g = plant.gravity_field().gravity_vector()
    f_expected_S = X_WS.rotation().inverse() @ (m * g)
    f = w[FORCE]
    assert np.linalg.norm(f - f_expected_S) < 0.01 * m * np.linalg.norm(g)
    # Direction: along gravity in world.
    f_W = X_WS.rotation() @ f
    assert f_W[2] < 0 and abs(f_W[2]) > 0.99 * np.linalg.norm(f_W)
    # Torque = p_SHcm x f, the hand's centre of mass offset from the flange.
    num = np.zeros(3)
    for b in hand:
        body = plant.get_body(b)
        X_WB = body.EvalPoseInWorld(pctx)
        num += body.get_mass(pctx) * (X_WB @ body.CalcCenterOfMassInBodyFrame(pctx))
    p_SHcm_S = X_WS.inverse() @ (num / m)
    tau_expected = np.cross(p_SHcm_S, f_expected_S)
    assert np.linalg.norm(w[TORQUE] - tau_expected) < 0.01 * np.linalg.norm(tau_expected) + 1e-4
    assert isinstance(X_WS, RigidTransform)
