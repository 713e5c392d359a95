"""Exploration LeafSystems and the closed-loop exploration diagram (thesis §3.1, §3.4, §3.6.1)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import SceneGraph, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.rendering import MultibodyPositionToGeometryPose

from vhdrake import exploration as ex
from vhdrake import objects
from vhdrake.core.contact import Contact
from vhdrake.experiments.exploration_sim import ExplorationSim, ExplorationSimParams
from vhdrake.station.fingertip_exploration import FingertipExplorationParams
from vhdrake.surface.estimate import GpisParams, estimate_surface
from vhdrake.systems.planners.exploration_planner import ExplorationPlanner, PlannerParams
from vhdrake.systems.plants.fingertip_kinematics import FingertipKinematics
from vhdrake.systems.sensors.fingertip_tactile_sensor import (
    FingertipTactileSensor,
    TactileSensorParams,
)

RADIUS = 0.005


def _sensor_rig(noise_deg):
    """A box (6 × 8 × 12 cm, welded at the origin) and a fingertip sphere posed by q."""
    builder = DiagramBuilder()
    sg = builder.AddSystem(SceneGraph())
    plant = MultibodyPlant(0.0)
    plant.RegisterAsSourceForSceneGraph(sg)
    objects.add_object_to_plant(plant, objects.load("box"), "object", RigidTransform(), fixed=True)
    body = plant.AddRigidBody(
        "tip", plant.AddModelInstance("tip"), SpatialInertia.SolidSphereWithMass(0.01, RADIUS)
    )
    gid = plant.RegisterCollisionGeometry(
        body, RigidTransform(), Sphere(RADIUS), "pad", CoulombFriction(0.5, 0.5)
    )
    plant.Finalize()
    to_pose = builder.AddSystem(MultibodyPositionToGeometryPose(plant))
    builder.Connect(to_pose.get_output_port(), sg.get_source_pose_port(plant.get_source_id()))
    dut = builder.AddSystem(
        FingertipTactileSensor(gid, TactileSensorParams(normal_noise_deg=noise_deg), 0.01)
    )
    builder.Connect(sg.get_query_output_port(), dut.query_object_input_port())
    builder.ExportInput(to_pose.get_input_port(), "q")
    diagram = builder.Build()
    diagram._keep = plant  # the plant only describes geometry; keep it alive
    return diagram, dut


def _q(p):
    return np.concatenate([[1.0, 0.0, 0.0, 0.0], p])


def test_tactile_sensor_touch_position_and_noise_free_normal():
    diagram, dut = _sensor_rig(0.0)
    context = diagram.CreateDefaultContext()
    sensor_context = dut.GetMyContextFromRoot(context)
    # Fingertip 1 cm above the +x face (x = 0.03): not pressed.
    diagram.get_input_port(0).FixValue(context, _q([0.03 + RADIUS + 0.01, 0.0, 0.0]))
    touch = dut.touch_output_port().Eval(sensor_context)
    assert touch[0] == 0.0 and touch[1] == 0.0
    # Pressed 0.3 mm into the face.
    diagram.get_input_port(0).FixValue(context, _q([0.03 + RADIUS - 3e-4, 0.01, 0.02]))
    touch = dut.touch_output_port().Eval(sensor_context)
    assert touch[0] == 1.0
    assert touch[1] == pytest.approx(20.0 * 0.3, rel=1e-3)  # hPa: 20 hPa/mm × 0.3 mm
    np.testing.assert_allclose(touch[2:5], [0.03 - 3e-4, 0.01, 0.02], atol=1e-6)
    np.testing.assert_allclose(touch[5:8], [1.0, 0.0, 0.0], atol=1e-9)
    sim = Simulator(diagram, context)
    sim.AdvanceTo(0.025)
    contacts = dut.contacts_output_port().Eval(sensor_context)
    assert len(contacts) == 1  # pressed and held: one touch, not one per step
    np.testing.assert_allclose(contacts[0].n_W, [1.0, 0.0, 0.0], atol=1e-9)


def test_tactile_sensor_normal_within_noise_model():
    """A touch on a face reports the true normal tilted by ~7.3° RMS (§3.6.2)."""
    diagram, dut = _sensor_rig(7.3)
    context = diagram.CreateDefaultContext()
    diagram.get_input_port(0).FixValue(context, _q([0.0, 0.0, 0.06 + RADIUS - 2e-4]))
    sim = Simulator(diagram, context)
    angles = []
    for seed in range(200):
        context.SetTimeStateAndParametersFrom(diagram.CreateDefaultContext())
        dut.set_seed(dut.GetMyMutableContextFromRoot(context), seed)
        sim.Initialize()
        sim.AdvanceTo(context.get_time() + 0.015)
        (c,) = dut.contacts_output_port().Eval(dut.GetMyContextFromRoot(context))
        angles.append(np.degrees(np.arccos(np.clip(c.n_W[2], -1, 1))))
    rms = np.sqrt(np.mean(np.square(angles)))
    assert 6.0 < rms < 8.6  # 200 draws: the RMS lies within ~±15 % of 7.3°
    assert max(angles) < 35.0


def test_fingertip_kinematics_integrates_velocity():
    dut = FingertipKinematics(period=0.01)
    context = dut.CreateDefaultContext()
    dut.set_pose(context, RigidTransform([0.1, 0.0, 0.0]))
    dut.V_WF_input_port().FixValue(context, [0.0, 0.0, 0.5, 0.02, 0.0, -0.01])
    Simulator(dut, context).AdvanceTo(1.0)
    X = dut.X_WF_output_port().Eval(context)
    np.testing.assert_allclose(X.translation(), [0.12, 0.0, -0.01], atol=1e-9)
    np.testing.assert_allclose(
        X.rotation().matrix(), RotationMatrix.MakeZRotation(0.5).matrix(), atol=1e-9
    )
    odo = dut.odometry_output_port().Eval(context)
    np.testing.assert_allclose(odo, [np.hypot(0.02, 0.01), 0.5], atol=1e-9)
    np.testing.assert_allclose(dut.q_output_port().Eval(context)[4:], X.translation())
    dut.V_WF_input_port().FixValue(context, [np.nan] * 6)
    with pytest.raises(ValueError, match="V_WF"):
        Simulator(dut, context).AdvanceTo(1.05)


def test_fingertip_kinematics_composes_rotations_in_W():
    """From a tilted start, ω about W's z rotates the fingertip about W's z (R = Rz · R0)."""
    dut = FingertipKinematics(period=0.01)
    context = dut.CreateDefaultContext()
    R0 = RotationMatrix.MakeXRotation(0.3)
    dut.set_pose(context, RigidTransform(R0, [0.0, 0.0, 0.0]))
    dut.V_WF_input_port().FixValue(context, [0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    Simulator(dut, context).AdvanceTo(1.0)
    X = dut.X_WF_output_port().Eval(context)
    expected = RotationMatrix.MakeZRotation(0.5).multiply(R0).matrix()
    np.testing.assert_allclose(X.rotation().matrix(), expected, atol=1e-9)
    q = dut.q_output_port().Eval(context)[:4]
    assert abs(np.linalg.norm(q) - 1.0) < 1e-12  # the state keeps a unit quaternion


def _planner_context(dut, p_WF, contacts, estimate, target):
    context = dut.CreateDefaultContext()
    dut.X_WF_input_port().FixValue(context, RigidTransform(p_WF))
    dut.contacts_input_port().FixValue(context, contacts)
    dut.estimate_input_port().FixValue(context, estimate)
    dut.initial_target_input_port().FixValue(context, target)
    return context


@pytest.mark.parametrize("strategy", ex.STRATEGIES)
def test_planner_initialize_then_plan_on_estimate(strategy):
    params = PlannerParams()
    dut = ExplorationPlanner(params, strategy, period=0.01)
    empty = estimate_surface(np.empty((0, 3)), np.empty((0, 3)), [], [], GpisParams())
    context = _planner_context(dut, [0.0, 0.0, 0.2], [], empty, [0.0, 0.0, 0.0])
    sim = Simulator(dut, context)
    sim.AdvanceTo(0.01)
    V = dut.V_WF_output_port().Eval(context)
    np.testing.assert_allclose(V, [0, 0, 0, 0, 0, -params.v0], atol=1e-12)  # INITIALIZE
    # First touch at the top of a sphere of radius 5 cm.
    top = Contact(p_W=[0.0, 0.0, 0.05], n_W=[0.0, 0.0, 1.0], time=0.01)
    estimate = estimate_surface(
        np.empty((0, 3)), np.empty((0, 3)), [top.p_W], [top.n_W], GpisParams(radius_min=0.1)
    )
    dut.contacts_input_port().FixValue(context, [top])
    dut.estimate_input_port().FixValue(context, empty)  # the estimator has not caught up yet
    dut.X_WF_input_port().FixValue(context, RigidTransform([0.0, 0.0, 0.05 + RADIUS]))
    sim.AdvanceTo(0.02)
    assert dut.status_output_port().Eval(context).mode == "wait"  # stopped on the touch
    assert not np.any(dut.V_WF_output_port().Eval(context))
    sim.AdvanceTo(0.03)
    assert dut.status_output_port().Eval(context).mode == "wait"  # waits for the estimate
    dut.estimate_input_port().FixValue(context, estimate)
    sim.AdvanceTo(0.04)
    status = dut.status_output_port().Eval(context)
    assert status.mode == "follow" and status.handled == 1
    np.testing.assert_allclose(status.v_n, [0, 0, -1], atol=1e-12)
    # The target lies on the estimate, and the trajectory starts at the fingertip.
    assert abs(float(estimate.mean(status.target[None])[0])) < 2e-3
    np.testing.assert_allclose(status.trajectory.position(0.0)[0], [0, 0, 0.05 + RADIUS])
    if strategy == "igef":
        assert np.linalg.norm(status.target - [0, 0, 0.05 + RADIUS]) < params.igef.R0
    V = dut.V_WF_output_port().Eval(context)
    assert np.linalg.norm(V[3:]) == pytest.approx(params.v0)
    assert V[5] > 0  # leaves against the approach direction (REQ 3)
    assert len(status.ratings) == len(status.candidates) > 10


def test_a_repeated_touch_fails_its_target_and_leaves_along_the_normals():
    # Wedged in a crease: the touch after a planned move lands 2 mm from the last contact
    # (and within Δm of the target, so it is no miss).
    dut = ExplorationPlanner(PlannerParams(delta_m=0.1), "igef", period=0.01)
    first = Contact(p_W=[0.0, 0.0, 0.05], n_W=[0.0, 0.0, 1.0], time=0.0)
    estimate = estimate_surface(
        np.empty((0, 3)), np.empty((0, 3)), [first.p_W], [first.n_W], GpisParams(radius_min=0.1)
    )
    r = [0.0, 0.0, 0.05 + RADIUS]
    context = _planner_context(dut, r, [first], estimate, [0.0, 0.0, 0.0])
    sim = Simulator(dut, context)
    sim.AdvanceTo(0.02)
    planned = dut.status_output_port().Eval(context)
    assert planned.mode == "follow" and not planned.failed_targets
    again = Contact(p_W=[0.002, 0.0, 0.05], n_W=[1.0, 0.0, 0.0], time=0.02)
    dut.contacts_input_port().FixValue(context, [first, again])
    sim.AdvanceTo(0.03)
    status = dut.status_output_port().Eval(context)
    assert status.mode == "wait"
    np.testing.assert_allclose(status.failed_targets[-1], planned.target)
    np.testing.assert_allclose(status.v_n, -np.array([1.0, 0.0, 1.0]) / np.sqrt(2), atol=1e-12)
    # Off, the same touch is an ordinary one.
    off = ExplorationPlanner(PlannerParams(delta_m=0.1, repeat_radius=0.0), "igef", period=0.01)
    context = _planner_context(off, r, [first], estimate, [0.0, 0.0, 0.0])
    sim = Simulator(off, context)
    sim.AdvanceTo(0.02)
    off.contacts_input_port().FixValue(context, [first, again])
    sim.AdvanceTo(0.03)
    status = off.status_output_port().Eval(context)
    assert not status.failed_targets
    assert not np.allclose(status.v_n, -np.array([1.0, 0.0, 1.0]) / np.sqrt(2), atol=1e-3)
    with pytest.raises(ValueError, match="repeat_radius"):
        PlannerParams(repeat_radius=-0.01)


def test_initialize_keeps_going_past_a_target_in_free_space():
    # The centre of a bowl or mug is not on the object: INITIALIZE holds its straight line.
    dut = ExplorationPlanner(period=0.01)
    empty = estimate_surface(np.empty((0, 3)), np.empty((0, 3)), [], [], GpisParams())
    context = _planner_context(dut, [0.0, 0.0, 0.2], [], empty, [0.0, 0.0, 0.0])
    sim = Simulator(dut, context)
    sim.AdvanceTo(0.01)
    V = np.array(dut.V_WF_output_port().Eval(context))
    dut.X_WF_input_port().FixValue(context, RigidTransform([0.0, 0.0, -0.05]))  # past it
    sim.AdvanceTo(0.05)
    np.testing.assert_allclose(dut.V_WF_output_port().Eval(context), V)
    assert V[5] < 0 and dut.status_output_port().Eval(context).mode == "init"


def test_planner_bad_inputs():
    with pytest.raises(ValueError, match="strategy"):
        ExplorationPlanner(strategy="greedy")
    with pytest.raises(ValueError, match="v0"):
        PlannerParams(v0=0.0)
    dut = ExplorationPlanner(period=0.01)
    empty = estimate_surface(np.empty((0, 3)), np.empty((0, 3)), [], [], GpisParams())
    context = _planner_context(dut, [0.0, 0.0, 0.2], [], empty, [np.nan, 0.0, 0.0])
    with pytest.raises(ValueError, match="initial_target"):
        Simulator(dut, context).AdvanceTo(0.01)


def test_handle_no_contact_after_overshooting_cube_corner():
    """Fig 3.4: the planned target lies beyond a cube's edge; the extended trajectory misses,
    and HANDLENOCONTACT (eq 3.86) brings the fingertip back into contact."""
    cube = objects.load("box", size=(0.06, 0.06, 0.06))
    c_p, c_n = np.array([0.022, 0.0, 0.03]), np.array([0.0, 0.0, 1.0])
    t_p, t_n = np.array([0.05, 0.0, 0.03]), np.array([0.0, 0.0, 1.0])  # estimate: flat top
    r, R = c_p + RADIUS * c_n, np.eye(3)
    v0, dt, delta_m = 0.05, 0.005, 0.02
    traj = ex.approach_trajectory(r, R, -c_n, t_p + RADIUS * t_n, t_n)
    tau, touched, recovered, v = 0.0, False, False, -c_n
    for _ in range(4000):
        depth = float(objects.signed_distance(cube, r[None])[0]) + RADIUS  # > 0: touching
        if depth > 0 and tau > 0.05:
            touched = True
            break
        if not recovered and tau > 1.0 and np.linalg.norm(r - traj.end) > delta_m:
            traj = ex.recovery_trajectory(r, R, v / np.linalg.norm(v), c_p, c_n)
            tau, recovered = 0.0, True
        v, w, tau = ex.follow_step(traj, tau, r, R, v0, 10.0, 2.0)
        r = r + v * dt
        R = ex.rotation_from_vector(w * dt) @ R
    assert recovered  # the planned path passed the corner without a touch
    assert touched  # ... and the recovery path hit the cube
    assert r[0] > 0.0  # on the side of the overshoot, not somewhere else


@pytest.fixture(scope="module")
def sphere_sim():
    return ExplorationSim(
        ExplorationSimParams(
            scene=FingertipExplorationParams(object_name="sphere"), max_contacts=60
        )
    )


def test_closed_loop_igef_explores_sphere(sphere_sim):
    result = sphere_sim.run("igef", seed=0)
    assert result.termination == "explored"
    assert result.explored >= 0.8
    assert result.num_contacts < 45
    assert result.prediction_error < 0.01  # local targets: the estimate predicts them well
    assert result.surface_rmse < 0.004
    # The RMSE is of the estimate of every contact, the last one included.
    assert sphere_sim.final_estimate_mesh()[1].num_contacts == result.num_contacts
    # Progress is recorded per touch and is monotone in distance.
    d = np.array(result.progress)[:, 0]
    assert len(d) == result.num_contacts and np.all(np.diff(d) >= 0)
    # Every touch lies on the true surface (within the step and fingertip size).
    C = np.array(result.contacts)[:, :3]
    assert np.max(np.abs(np.linalg.norm(C, axis=1) - 0.04)) < 1.5e-3


def test_context_reset_reproduces_a_run(sphere_sim):
    a = sphere_sim.run("rnd", seed=3, max_time=4.0)
    b = sphere_sim.run("rnd", seed=3, max_time=4.0)
    assert a.num_contacts == b.num_contacts > 1
    np.testing.assert_allclose(a.contacts, b.contacts)
    assert a.distance == pytest.approx(b.distance)


def test_exploration_sim_bad_inputs(sphere_sim):
    with pytest.raises(ValueError, match="object_position"):
        scene = FingertipExplorationParams(object_name="sphere", object_position=(3.0, 0, 0))
        ExplorationSim(ExplorationSimParams(scene=scene))
    with pytest.raises(ValueError, match="start_position"):
        sphere_sim.run("igef", seed=0, start_pose=RigidTransform([0.0, 0.0, 0.01]))
    with pytest.raises(ValueError, match="strategy"):
        sphere_sim.run("greedy", seed=0)


def test_fingertip_exploration_diagram_runs_any_seed(sphere_sim):
    """The station-layer diagram: named systems, and set_run checks then prepares a context."""
    station = sphere_sim.station
    names = {s.get_name() for s in station.diagram.GetSystems()}
    assert {
        "fingertip_kinematics",
        "fingertip_tactile_sensor",
        "exploration_planner",
        "initial_target",
    } <= names
    context = station.diagram.CreateDefaultContext()
    with pytest.raises(ValueError, match="strategy"):
        station.set_run(context, station.start_pose(0), 0, "greedy")
    with pytest.raises(ValueError, match="start_position"):
        station.set_run(context, RigidTransform(), 0, "igef")
    for seed in (1, 2):
        X_WF = station.start_pose(seed)
        station.set_run(context, X_WF, seed, "rnd")
        kin = station.kinematics
        X = kin.X_WF_output_port().Eval(kin.GetMyContextFromRoot(context))
        np.testing.assert_allclose(X.GetAsMatrix4(), X_WF.GetAsMatrix4(), atol=1e-12)
    assert not np.allclose(station.start_pose(1).translation(), station.start_pose(2).translation())


def test_explore_app_loop_once():
    app = Path(__file__).resolve().parents[1] / "apps" / "explore.py"
    out = subprocess.run(
        [sys.executable, str(app), "--loop_once", "--object", "sphere", "--strategy", "gpv"],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    ).stdout
    summary = json.loads(out)
    assert summary["num_contacts"] == 5 and summary["strategy"] == "gpv"


def test_exploration_meshcat_drawing():
    """Table 3.4 drawing: object, estimate, fingertip, path, contacts, rated candidates."""
    from pydrake.geometry import Meshcat

    from vhdrake.visualization import rating_colors

    meshcat = Meshcat()
    params = ExplorationSimParams(
        scene=FingertipExplorationParams(object_name="box"), max_contacts=3
    )
    sim = ExplorationSim(params, meshcat=meshcat)
    result = sim.run("igef", seed=1)
    assert result.num_contacts == 3
    for path in (
        "object",
        "gpis/mesh",
        "exploration/fingertip",
        "exploration/path",
        "exploration/contacts",
        "exploration/candidates",
        "exploration/plan",
    ):
        assert meshcat.HasPath(f"/vhdrake/{path}"), path
    colors = rating_colors(np.array([0.0, 0.5, 1.0]))
    assert colors[0, 0] > colors[0, 1] and colors[2, 1] > colors[2, 0]  # red → green
