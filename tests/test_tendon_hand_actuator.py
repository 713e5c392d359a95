"""TendonHandActuator: unit contract, free closing vs quasi-static, blocked proximal, thumb."""

import numpy as np
import pytest
from pydrake.geometry import (
    CollisionFilterDeclaration,
    Cylinder,
    GeometrySet,
    ProximityProperties,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph,
    CoulombFriction,
    DiscreteContactApproximation,
    MultibodyPlant,
)
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from vhdrake.control import tendon
from vhdrake.robot import armar6 as A
from vhdrake.systems.controllers.tendon_hand_actuator import TendonHandActuator, TendonMotorParams

DT = 2e-3
HAND = set(A.finger_joint_names() + A.thumb_joint_names())
FINGER_LINKS = [f"{n}_link" for n in A.finger_joint_names()]


def palm_pose_at_nominal():
    plant = MultibodyPlant(0.0)
    A.add_armar6(plant)
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    return plant.GetBodyByName(A.palm_body_name("right")).EvalPoseInWorld(ctx)


def build(obstacles=(), gravity=False, thumb_touches_fingers=True):
    """ARMAR-6 at nominal with every non-hand joint locked; rods (X_WR, radius) welded.
    ``thumb_touches_fingers=False`` filters thumb–finger contact (the closing thumb meets the
    index's proximal segment: opposition, not free closing)."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, DT)
    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap)
    inst = A.add_armar6(plant)
    for k, (X_WR, radius) in enumerate(obstacles):
        props = ProximityProperties()
        props.AddProperty("material", "coulomb_friction", CoulombFriction(0.3, 0.3))
        plant.RegisterCollisionGeometry(
            plant.world_body(), X_WR, Cylinder(radius, 0.02), f"rod_{k}", props
        )
    if not gravity:
        plant.mutable_gravity_field().set_gravity_vector([0, 0, 0])
    plant.Finalize()
    if not thumb_touches_fingers:

        def geometries(prefix):
            ids = []
            for b in plant.GetBodyIndices(inst):
                if plant.get_body(b).name().startswith(prefix):
                    ids += plant.GetCollisionGeometriesForBody(plant.get_body(b))
            return GeometrySet(ids)

        scene_graph.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeBetween(
                geometries("HandR_Thumb"),
                GeometrySet(
                    [
                        g
                        for n in FINGER_LINKS
                        for g in plant.GetCollisionGeometriesForBody(plant.GetBodyByName(n))
                    ]
                ),
            )
        )
    act = builder.AddSystem(TendonHandActuator(plant, period=DT))
    builder.Connect(plant.get_state_output_port(), act.plant_state_input_port())
    builder.Connect(
        act.generalized_force_output_port(), plant.get_applied_generalized_force_input_port()
    )
    diagram = builder.Build()
    return diagram, plant, inst, act


def simulate(parts, finger_cmd, thumb_cmd, T, record=None):
    """Final positions and, every ``record`` s, a trace row: t, the tendon state, positions."""
    diagram, plant, inst, act = parts
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    pctx = plant.GetMyMutableContextFromRoot(ctx)
    for j in plant.GetJointIndices(inst):
        joint = plant.get_joint(j)
        if joint.num_velocities() and joint.name() not in HAND:
            joint.Lock(pctx)
    actx = act.GetMyMutableContextFromRoot(ctx)
    act.finger_command_input_port().FixValue(actx, [finger_cmd])
    act.thumb_command_input_port().FixValue(actx, [thumb_cmd])
    trace = []
    if record is None:
        sim.AdvanceTo(T)
    else:
        for t in np.arange(record, T + 1e-9, record):
            sim.AdvanceTo(t)
            tendon_state = act.tendon_state_output_port().Eval(actx)
            trace.append((t, *tendon_state, *plant.GetPositions(pctx)))
    return plant.GetPositions(pctx), np.array(trace)


def angles(plant, q, names):
    return q[[plant.GetJointByName(n).position_start() for n in names]]


@pytest.fixture(scope="module")
def free_hand():
    return build(thumb_touches_fingers=False)


def test_unit_contract():
    plant = MultibodyPlant(DT)
    A.add_armar6(plant)
    plant.Finalize()
    dut = TendonHandActuator(plant)
    ctx = dut.CreateDefaultContext()
    x = np.concatenate([plant.GetPositions(plant.CreateDefaultContext()), np.zeros(47)])
    i_idx = plant.GetJointByName("HandR_Index2").position_start()
    x[i_idx] = 0.3
    dut.plant_state_input_port().FixValue(ctx, x)
    dut.finger_command_input_port().FixValue(ctx, [0.5])
    dut.thumb_command_input_port().FixValue(ctx, [0.0])
    # Zero tension: the springs alone act, opening (negative) on the hand joints only.
    tau = dut.generalized_force_output_port().Eval(ctx)
    assert tau.shape == (plant.num_velocities(),)
    p = tendon.finger_params("index")
    v_idx = plant.GetJointByName("HandR_Index2").velocity_start()
    assert tau[v_idx] == pytest.approx(-p.spring_stiffness[1] * (0.3 + p.spring_pretension[1]))
    hand_v = {plant.GetJointByName(n).velocity_start() for n in HAND}
    others = [i for i in range(plant.num_velocities()) if i not in hand_v]
    assert np.all(tau[others] == 0.0)
    assert np.all(tau[sorted(hand_v)] < 0.0)
    # After updates the finger reference moves towards the command and tension builds up.
    for _ in range(50):
        ctx.get_mutable_discrete_state().SetFrom(dut.EvalUniquePeriodicDiscreteUpdate(ctx))
    F = dut.tendon_tension_output_port().Eval(ctx)
    assert F[0] > 0.0 and F[1] == 0.0
    state = dut.tendon_state_output_port().Eval(ctx)
    assert 0.0 < state[1] < 0.5  # slewing reference
    assert dut.generalized_force_output_port().Eval(ctx)[v_idx] > tau[v_idx]
    dut.finger_command_input_port().FixValue(ctx, [1.5])
    with pytest.raises(ValueError, match="finger_command"):
        dut.EvalUniquePeriodicDiscreteUpdate(ctx)
    with pytest.raises(ValueError, match="servo_stiffness"):
        TendonMotorParams(servo_stiffness=0.0)


@pytest.mark.parametrize("cmd", [0.0, 0.25, 0.5, 0.75, 1.0])
def test_free_closing_matches_quasi_static(free_hand, cmd):
    """Without contact (or gravity, which the quasi-static model leaves out) the hand settles
    within 3° of the eqs 4.16–4.18 solution; fingers and thumb closed in separate runs and
    thumb–finger contact filtered, because the closing thumb meets the index (opposition)."""
    plant = free_hand[1]
    q, _ = simulate(free_hand, cmd, 0.0, 2.0)
    for f in A.FINGER_NAMES:
        th = angles(plant, q, [f"HandR_{f}{k}" for k in (1, 2, 3)])
        expected = tendon.quasi_static_closing(cmd, tendon.finger_params(f.lower()))
        assert np.degrees(np.abs(th - expected)).max() < 3.0, (f, th, expected)
    q, _ = simulate(free_hand, 0.0, cmd, 2.0)
    th = angles(plant, q, A.thumb_joint_names())
    expected = tendon.quasi_static_closing(cmd, tendon.thumb_params())
    assert np.degrees(np.abs(th - expected)).max() < 3.0, (th, expected)
    if 0.1 < cmd < 0.9:  # the solution is not trivial (all joints moved, none at a limit)
        assert np.all((expected > 0.05) & (expected < np.pi / 2 - 0.05))


def test_free_thumb_closes_along_the_quasi_static_curve(free_hand):
    """Not only where it settles: while the thumb closes (a step command, so as fast as its
    motor goes) its joints stay within 3° of the quasi-static solution for the closure reached,
    proximal joint first. So where the simulated thumb curls distal first at an object, the
    contact did it, not the actuation."""
    plant = free_hand[1]
    _, trace = simulate(free_hand, 0.0, 1.0, 0.6, record=0.05)
    q = trace[:, trace.shape[1] - plant.num_positions() :]
    p = tendon.thumb_params()
    checked = 0
    for row in q:
        th = angles(plant, row, A.thumb_joint_names())
        fraction = float(tendon.closure_fraction(th, p))
        if fraction > 0.3:  # at first the distal segment, of lower inertia, leads by a few °
            expected = tendon.quasi_static_closing(fraction, p)
            assert np.degrees(np.abs(th - expected)).max() < 3.0, (fraction, th, expected)
            checked += 1
    assert checked >= 8
    mid = angles(plant, q[4], A.thumb_joint_names())  # t = 0.25 s, about half closed
    assert mid[0] > mid[1] + np.radians(15), np.degrees(mid)


def test_blocked_proximal_medial_and_distal_keep_closing():
    X_WP = palm_pose_at_nominal()
    rods = []
    plant0 = MultibodyPlant(0.0)
    A.add_armar6(plant0)
    plant0.Finalize()
    for f in A.FINGER_NAMES:
        joint = plant0.GetJointByName(f"HandR_{f}1")
        base = joint.frame_on_parent().GetFixedPoseInBodyFrame().translation()
        # A rod across the proximal segment, 30 mm out and 25 mm in front of it (palm side).
        X_PR = RigidTransform(RotationMatrix(), base + [0.03, -0.025, 0.0])
        rods.append((X_WP @ X_PR, 0.005))
    parts = build(obstacles=rods)
    plant = parts[1]
    cmd = 0.6
    q, _ = simulate(parts, cmd, 0.0, 2.5)
    for f in A.FINGER_NAMES:
        p = tendon.finger_params(f.lower())
        free = tendon.quasi_static_closing(cmd, p)
        th = angles(plant, q, [f"HandR_{f}{k}" for k in (1, 2, 3)])
        assert th[0] < free[0] - np.radians(25), (f, np.degrees(th), np.degrees(free))
        # Medial and distal take up the tendon: they close beyond the free solution.
        assert th[1] > free[1] + np.radians(10), (f, np.degrees(th), np.degrees(free))
        assert th[2] > free[2] + np.radians(10), (f, np.degrees(th), np.degrees(free))
        # ... consistent with the quasi-static model with the proximal joint blocked.
        blocked = tendon.quasi_static_closing(cmd, p, blocked={0: float(th[0])})
        assert np.degrees(np.abs(th[1:] - blocked[1:])).max() < 6.0, (
            f,
            np.degrees(th),
            np.degrees(blocked),
        )


def test_thumb_closes_faster_than_fingers(free_hand):
    """Equal commands: the thumb motor pulls one 2-joint chain, the finger motor four 3-joint
    chains (more travel, 4x the load, so a slower motor): the thumb is ahead (thesis §4.5.4)."""
    cmd = 0.6
    _, tf = simulate(free_hand, cmd, 0.0, 1.5, record=0.02)
    _, tt = simulate(free_hand, 0.0, cmd, 1.5, record=0.02)

    def t90(trace, col):
        k = np.argmax(trace[:, col] >= 0.9 * cmd)
        assert trace[k, col] >= 0.9 * cmd
        return trace[k, 0]

    t_fingers, t_thumb = t90(tf, 1), t90(tt, 3)
    assert t_thumb < 0.8 * t_fingers, (t_thumb, t_fingers)
