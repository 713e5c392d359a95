"""Station: scenario loading, diagram contract, head camera ground truth, 1 s closing smoke."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from vhdrake.station import (
    SCENARIO_DIR,
    MakeVhStation,
    Scenario,
    VhStation,
    fix_station_inputs,
    load_scenario,
    scenario_to_yaml,
)

REPO = Path(__file__).resolve().parent.parent


def test_scenario_files_load_and_round_trip():
    for path in sorted(SCENARIO_DIR.glob("*.yaml")):
        s = load_scenario(path)
        assert isinstance(s, Scenario)
        again = load_scenario(text=scenario_to_yaml(s))
        assert scenario_to_yaml(again) == scenario_to_yaml(s)
        assert again.object == s.object and again.camera == s.camera
    s = load_scenario(SCENARIO_DIR / "default.yaml")
    assert s.plant_config.discrete_contact_approximation == "sap"
    assert s.plant_config.contact_model == "hydroelastic_with_fallback"


@pytest.mark.parametrize(
    "text, match",
    [
        ("object: {nme: box}", "nme"),
        ("object: [1, 2", "malformed"),
        ("table: {top_height: abc}", "abc"),
        ("object: {xy: [1]}", "object.xy"),
        ("hand: {finger_command: 1.5}", "hand.finger_command"),
        ("hand: {max_motor_force: -5}", "hand.max_motor_force"),
        ("hand: {max_motor_force: .nan}", "hand.max_motor_force"),
        ("hand: {contact: rubber}", "hand.contact"),
        ("hand: {pad_modulus: 0}", "hand.pad_modulus"),
        ("hand: {pad_resolution: .nan}", "hand.pad_resolution"),
        ("robot: {posture: dance}", "dance"),
    ],
)
def test_bad_scenarios_raise_clear_errors(text, match):
    with pytest.raises(ValueError, match=match):
        load_scenario(text=text)


def test_scenario_text_overlays_the_file():
    """Defaults ← file ← text, as manipulation's LoadScenario: the text changes single fields
    and leaves the file's others."""
    path = SCENARIO_DIR / "default.yaml"
    file_only = load_scenario(path)
    s = load_scenario(path, "camera: {enabled: false, rate_hz: 10.0}\nobject: {yaw_deg: 5.0}")
    assert not s.camera.enabled and s.camera.rate_hz == 10.0
    assert s.object.yaw_deg == 5.0
    assert s.object.name == file_only.object.name and s.object.params == file_only.object.params
    assert s.object.xy == file_only.object.xy and s.table == file_only.table
    assert load_scenario(text="random_seed: 3").random_seed == 3
    assert scenario_to_yaml(load_scenario()) == scenario_to_yaml(Scenario())
    with pytest.raises(ValueError, match="scenario text"):
        load_scenario(path, "camera: {nope: 1}")


def test_station_returns_typed_handles():
    s = Scenario()
    s.camera.enabled = False
    station = MakeVhStation(s)
    assert isinstance(station, VhStation)
    assert station.plant() is station.GetSubsystemByName("plant")
    assert station.scene_graph() is station.GetSubsystemByName("scene_graph")
    info = station.info
    plant = station.plant()
    assert plant.GetModelInstanceName(info.robot_instance) == "armar6"
    assert info.object_body.model_instance() == info.object_instance
    assert info.tcp_frame.name() == "right_tcp" and info.head_camera is None
    assert info.scenario is not s  # a copy: later edits change nothing
    assert scenario_to_yaml(info.scenario) == scenario_to_yaml(s)
    builder = DiagramBuilder()  # the same object inside a larger diagram
    assert builder.AddSystem(station) is station


def test_one_station_runs_any_noise_seed():
    """The noise seed comes from the context: one diagram, two seeds → different depth and
    F/T noise; the same seed twice → identical outputs; the default is scenario.random_seed."""
    s = load_scenario(
        SCENARIO_DIR / "default.yaml",
        "random_seed: 4\n"
        "camera: {depth_noise_std_at_1m: 0.002, dropout_probability: 0.05}\n"
        "wrist_ft: {noise_std: [0.3, 0.3, 0.3, 0.03, 0.03, 0.03]}\n",
    )
    station = MakeVhStation(s)

    def run(seed):
        ctx = station.CreateDefaultContext()
        fix_station_inputs(station, ctx)
        if seed is not None:
            station.set_noise_seed(ctx, seed)
        assert station.noise_seed(ctx) == (s.random_seed if seed is None else seed)
        Simulator(station, ctx).AdvanceTo(0.01)
        depth = station.GetOutputPort("head_camera.depth_image").Eval(ctx).data.copy()
        wrench = np.array(station.GetOutputPort("wrist_ft.wrench").Eval(ctx))
        return depth, wrench

    d1, w1 = run(1)
    d2, w2 = run(2)
    d1_again, w1_again = run(1)
    assert not np.array_equal(d1, d2, equal_nan=True) and not np.allclose(w1, w2)
    assert np.array_equal(d1, d1_again, equal_nan=True) and np.array_equal(w1, w1_again)
    d_default, w_default = run(None)
    d4, w4 = run(4)
    assert np.array_equal(d_default, d4, equal_nan=True) and np.array_equal(w_default, w4)


def test_unknown_object_raises():
    s = Scenario()
    s.object.name = "no_such_object_xyz"
    s.camera.enabled = False
    with pytest.raises(ValueError, match="no_such_object_xyz"):
        MakeVhStation(s)
    with pytest.raises(FileNotFoundError):
        load_scenario(SCENARIO_DIR / "does_not_exist.yaml")


@pytest.fixture(scope="module")
def station():
    s = load_scenario(SCENARIO_DIR / "default.yaml")
    return MakeVhStation(s)


def test_station_ports_and_subsystems(station):
    for name in ("arm.X_WG_desired", "hand.finger_command", "hand.thumb_command"):
        assert station.HasInputPort(name)
    for name in (
        "head_camera.rgb_image",
        "head_camera.depth_image",
        "head_camera.label_image",
        "head_camera.X_WC",
        "wrist_ft.wrench",
        "plant.state",
        "hand.tendon_state",
        "arm.desired_state",
    ):
        assert station.HasOutputPort(name), name
    for name in ("plant", "scene_graph", "arm_controller", "hand_actuator", "wrist_ft_sensor"):
        station.GetSubsystemByName(name)
    plant = station.plant()
    assert plant.time_step() > 0
    assert plant.get_discrete_contact_approximation().name == "kSap"


def test_default_pose_has_no_collisions(station):
    ctx = station.CreateDefaultContext()
    qo = station.GetOutputPort("query_object").Eval(ctx)
    inspector = qo.inspector()
    pairs = []
    for p in qo.ComputePointPairPenetration():
        a = inspector.GetName(inspector.GetFrameId(p.id_A))
        b = inspector.GetName(inspector.GetFrameId(p.id_B))
        pairs.append(tuple(sorted((a, b))))
    # The only contact at t = 0 is the object resting on the table (touching, not penetrating
    # beyond a fraction of a millimetre).
    robot_pairs = [p for p in pairs if any("armar6::" in n for n in p)]
    assert not robot_pairs, robot_pairs
    frames = {inspector.GetName(inspector.GetFrameId(g)) for g in inspector.GetAllGeometryIds()}
    assert sum("armar6::" in n for n in frames) > 30  # the check does see the robot
    # Clearance: the robot keeps > 1 cm from the table and the object in the nominal pose.
    table_and_object = [
        g
        for g in inspector.GetAllGeometryIds()
        if "armar6::" not in inspector.GetName(inspector.GetFrameId(g))
    ]
    for d in qo.ComputeSignedDistancePairwiseClosestPoints(0.01):
        names = {
            inspector.GetName(inspector.GetFrameId(d.id_A)),
            inspector.GetName(inspector.GetFrameId(d.id_B)),
        }
        if {d.id_A, d.id_B} & set(table_and_object) and any("armar6::" in n for n in names):
            raise AssertionError(f"robot within 1 cm of the scene: {names}, {d.distance}")


def test_head_camera_sees_object_with_true_depth(station):
    ctx = station.CreateDefaultContext()
    fix_station_inputs(station, ctx)
    plant = station.plant()
    pctx = plant.GetMyContextFromRoot(ctx)
    X_WC = station.GetOutputPort("head_camera.X_WC").Eval(ctx)
    X_WC_model = plant.GetFrameByName("head_camera").CalcPoseInWorld(pctx)
    assert X_WC.IsNearlyEqualTo(X_WC_model, 1e-9)
    # Render: the held depth image is sampled by the periodic event at t = 0, which the first
    # step processes (before it the hold outputs an empty image).
    sim = Simulator(station, ctx)
    sim.AdvanceTo(1e-4)
    depth = station.GetOutputPort("head_camera.depth_image").Eval(ctx).data[:, :, 0]
    label = station.GetOutputPort("head_camera.label_image").Eval(ctx).data[:, :, 0]
    assert depth.shape == (480, 640)
    body = plant.GetBodyByName("body", station.info.object_instance)
    mask = label == int(body.index())
    assert mask.sum() > 500, f"object covers only {mask.sum()} pixels"
    # Ground truth: cast each object pixel's ray against the object's mesh.
    obj = station.info.object_model
    X_WO = body.EvalPoseInWorld(pctx)
    mesh = obj.mesh.copy()
    mesh.apply_transform((X_WC.inverse() @ X_WO).GetAsMatrix4())
    cam = station.GetSubsystemByName("head_camera")
    info = cam.default_depth_render_camera().core().intrinsics()
    v, u = np.nonzero(mask)
    dirs = np.stack(
        [(u + 0.5 - info.center_x()) / info.focal_x(), (v + 0.5 - info.center_y()) / info.focal_y()]
        + [np.ones_like(u, dtype=float)],
        axis=1,
    )
    locs, ray_idx, _ = trimesh.ray.ray_triangle.RayMeshIntersector(mesh).intersects_location(
        np.zeros_like(dirs), dirs, multiple_hits=False
    )
    z_true = np.full(len(u), np.nan)
    z_true[ray_idx] = locs[:, 2]
    hit = np.isfinite(z_true)
    assert hit.mean() > 0.95
    err = np.abs(depth[v[hit], u[hit]] - z_true[hit])
    # On the silhouette (all object pixels, edges included), depth within 1 cm of the truth.
    assert np.quantile(err, 0.98) < 0.01, np.quantile(err, [0.5, 0.9, 0.98, 1.0])
    assert np.median(err) < 0.002
    # The colour image renders on demand.
    rgb = station.GetOutputPort("head_camera.rgb_image").Eval(ctx).data
    assert rgb.shape == (480, 640, 4) and rgb[mask][:, :3].std() < rgb[:, :, :3].std()


def _close_on_soup_can(
    thumb_command: float, near_rigid_threshold: float | None = None, hand_contact: str = "point"
):
    """The station of ``grasp_soup_can.yaml`` (no camera: it has its own test) with the hand
    commanded down onto the can, fingers closed and the thumb at ``thumb_command``; SAP's β
    replaced where given. Returns (station, simulator, root context, plant context)."""
    s = load_scenario(SCENARIO_DIR / "grasp_soup_can.yaml")
    s.camera.enabled = False
    s.hand.contact = hand_contact
    if near_rigid_threshold is not None:
        s.plant_config.sap_near_rigid_threshold = near_rigid_threshold
    station = MakeVhStation(s)
    plant = station.plant()
    sim = Simulator(station)
    ctx = sim.get_mutable_context()
    pctx = plant.GetMyContextFromRoot(ctx)
    X0 = plant.GetFrameByName("right_tcp").CalcPoseInWorld(pctx)
    target = RigidTransform(X0.rotation(), [0.551, -0.249, 0.93])
    fix_station_inputs(
        station, ctx, X_WG_desired=target, finger_command=1.0, thumb_command=thumb_command
    )
    return station, sim, ctx, pctx


def test_station_simulates_one_second_hand_closing_on_ycb_object():
    station, sim, ctx, pctx = _close_on_soup_can(thumb_command=0.6)
    plant = station.plant()
    hand_bodies = {
        int(b)
        for b in plant.GetBodyIndices(station.info.robot_instance)
        if plant.get_body(b).name().startswith("HandR_")
    }
    obj_body = int(plant.GetBodyByName("body", station.info.object_instance).index())
    touched = False
    for t in np.arange(0.1, 1.0 + 1e-9, 0.1):
        sim.AdvanceTo(t)
        cr = station.GetOutputPort("plant.contact_results").Eval(ctx)
        for i in range(cr.num_point_pair_contacts()):
            info = cr.point_pair_contact_info(i)
            pair = {int(info.bodyA_index()), int(info.bodyB_index())}
            touched |= obj_body in pair and bool(pair & hand_bodies)
    assert touched, "the closing hand never touched the object"
    X = plant.GetFrameByName("right_tcp").CalcPoseInWorld(pctx)
    assert abs(X.translation()[2] - 0.93) < 0.02  # the arm moved the hand down
    closure = station.GetOutputPort("hand.tendon_state").Eval(ctx)
    assert closure[0] > 0.3  # fingers closed (as far as the object lets them)
    w = station.GetOutputPort("wrist_ft.wrench").Eval(ctx)
    assert np.all(np.isfinite(w)) and np.linalg.norm(w[:3]) > 1.0


def test_compliant_hand_pads_touch_the_object_over_patches():
    """With ``hand.contact: hydroelastic`` the closing digits meet the (compliant) can in
    hydroelastic contact patches, not in the rigid capsules' point contacts."""
    station, sim, ctx, _ = _close_on_soup_can(thumb_command=0.6, hand_contact="hydroelastic")
    plant, inspector = station.plant(), station.scene_graph().model_inspector()
    obj = station.info.object_body.index()

    def hand_and_object(bodies):
        names = [plant.get_body(b).name() for b in bodies if b != obj]
        return obj in bodies and any(n.startswith("HandR_") for n in names)

    patches = points = 0
    for t in np.arange(0.1, 1.0 + 1e-9, 0.1):
        sim.AdvanceTo(t)
        cr = station.GetOutputPort("plant.contact_results").Eval(ctx)
        for i in range(cr.num_hydroelastic_contacts()):
            surface = cr.hydroelastic_contact_info(i).contact_surface()
            ids = (surface.id_M(), surface.id_N())
            bodies = [plant.GetBodyFromFrameId(inspector.GetFrameId(g)).index() for g in ids]
            patches += hand_and_object(bodies) and surface.num_faces() > 0
        for i in range(cr.num_point_pair_contacts()):
            c = cr.point_pair_contact_info(i)
            points += hand_and_object([c.bodyA_index(), c.bodyB_index()])
    assert patches > 0 and points == 0, (patches, points)


@pytest.mark.parametrize("beta", [1.0, 0.1])
def test_how_far_the_squeezing_hand_sinks_into_the_object(beta):
    """Fingers and thumb closed with full tendon force on the soup can for 2 s. The hand's links
    weigh 5–40 g; SAP softens a contact whose time scale is below β × the 2 ms step, so with
    Drake's β = 1 (the scenario's) the thumb sinks 5.4 mm at 34 N and keeps sinking, while
    with β = 0.1 (``--near_rigid_threshold 0.1`` of the execution benchmarks) no link sinks
    more than 0.3 mm and the thumb presses twice as hard."""
    station, sim, ctx, _ = _close_on_soup_can(thumb_command=1.0, near_rigid_threshold=beta)
    plant = station.plant()
    obj = station.info.object_body.index()
    deepest, force = 0.0, 0.0
    for t in np.arange(0.25, 2.0 + 1e-9, 0.25):
        sim.AdvanceTo(t)
        cr = station.GetOutputPort("plant.contact_results").Eval(ctx)
        for i in range(cr.num_point_pair_contacts()):
            c = cr.point_pair_contact_info(i)
            other = c.bodyB_index() if c.bodyA_index() == obj else c.bodyA_index()
            name = plant.get_body(other).name()
            if obj in (c.bodyA_index(), c.bodyB_index()) and name.startswith("HandR_"):
                deepest = max(deepest, c.point_pair().depth)
                force = max(force, float(np.linalg.norm(c.contact_force())))
    if beta == 1.0:
        assert deepest > 3e-3 and force < 50.0, (deepest, force)
    else:
        assert deepest < 1e-3 and force > 50.0, (deepest, force)


def test_arm_holds_pose_and_ft_reads_hand_weight():
    s = Scenario()
    s.camera.enabled = False
    station = MakeVhStation(s)
    plant = station.plant()
    sim = Simulator(station)
    ctx = sim.get_mutable_context()
    X0 = fix_station_inputs(station, ctx)
    sim.AdvanceTo(0.3)
    pctx = plant.GetMyContextFromRoot(ctx)
    X = plant.GetFrameByName("right_tcp").CalcPoseInWorld(pctx)
    assert np.linalg.norm(X.translation() - X0.translation()) < 2e-3
    w = station.GetOutputPort("wrist_ft.wrench").Eval(ctx)
    m_hand = sum(
        plant.get_body(b).default_mass()
        for b in plant.GetBodyIndices(station.info.robot_instance)
        if plant.get_body(b).name().startswith("HandR_")
    )
    assert np.linalg.norm(w[:3]) == pytest.approx(m_hand * 9.81, rel=0.05)


@pytest.mark.parametrize("app", ["view_station.py", "bench_station.py"])
def test_apps_run_loop_once(app, tmp_path):
    args = [sys.executable, str(REPO / "apps" / app), "--loop_once"]
    if app == "bench_station.py":
        args += ["--json", str(tmp_path / "bench.json"), "--quick"]
    r = subprocess.run(args, capture_output=True, text=True, timeout=240, cwd=REPO)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-4000:]
    if app == "bench_station.py":
        import json

        data = json.loads((tmp_path / "bench.json").read_text())
        assert data["rtf_without_camera"] > 0 and data["camera_ms_per_frame"] > 0


@pytest.mark.parametrize("snapshot", [False, True])
def test_a_snapshot_camera_keeps_its_first_frame(snapshot):
    """The object is moved 10 cm at t = 0.1 s: the streaming camera's depth image shows it
    by t = 0.2 s, the snapshot camera (``camera.snapshot``) keeps the frame of t = 0."""
    s = Scenario()
    s.camera.snapshot = snapshot
    station = MakeVhStation(s)
    ctx = station.CreateDefaultContext()
    fix_station_inputs(station, ctx)
    sim = Simulator(station, ctx)
    sim.AdvanceTo(1e-4)
    first = station.GetOutputPort("head_camera.depth_image").Eval(ctx).data.copy()
    sim.AdvanceTo(0.1)
    plant = station.plant()
    pctx = plant.GetMyMutableContextFromRoot(ctx)
    body = station.info.object_body
    X = plant.EvalBodyPoseInWorld(pctx, body)
    plant.SetFreeBodyPose(pctx, body, RigidTransform(X.rotation(), X.translation() + [0, 0.1, 0]))
    sim.AdvanceTo(0.2)
    later = station.GetOutputPort("head_camera.depth_image").Eval(ctx).data
    changed = int(np.sum(~np.isclose(later, first, rtol=0.0, atol=0.01)))  # inf: no return
    assert (changed == 0) if snapshot else (changed > 500), changed


def test_depth_camera_noise_unit():
    from pydrake.common.value import AbstractValue
    from pydrake.systems.sensors import ImageDepth32F

    from vhdrake.systems.sensors.depth_camera_noise import DepthCameraNoise

    image = ImageDepth32F(64, 48)
    image.mutable_data[:, :, 0] = 2.0
    image.mutable_data[0, :, 0] = np.inf  # too far stays too far
    clean = DepthCameraNoise()
    ctx = clean.CreateDefaultContext()
    clean.depth_image_input_port().FixValue(ctx, AbstractValue.Make(image))
    assert np.array_equal(clean.depth_image_output_port().Eval(ctx).data, image.data)

    dut = DepthCameraNoise(
        std_at_1m=0.005, dropout_probability=0.1, frame_rate_hz=30, default_seed=1
    )
    ctx = dut.CreateDefaultContext()
    dut.depth_image_input_port().FixValue(ctx, AbstractValue.Make(image))
    z = dut.depth_image_output_port().Eval(ctx).data[1:, :, 0].copy()
    valid = z > 0
    assert 0.05 < 1 - valid.mean() < 0.15  # dropout
    assert np.std(z[valid]) == pytest.approx(0.005 * 4.0, rel=0.2)  # σ = 0.005 m × z²
    assert np.all(np.isinf(dut.depth_image_output_port().Eval(ctx).data[0, :, 0]))
    ctx.SetTime(0.01)  # same frame → same noise
    assert np.array_equal(dut.depth_image_output_port().Eval(ctx).data[1:, :, 0], z)
    ctx.SetTime(0.05)  # next frame → new noise
    assert not np.array_equal(dut.depth_image_output_port().Eval(ctx).data[1:, :, 0], z)
    ctx.SetTime(0.0)  # another seed in the same context → other noise; back → the same
    dut.set_seed(ctx, 2)
    assert not np.array_equal(dut.depth_image_output_port().Eval(ctx).data[1:, :, 0], z)
    dut.set_seed(ctx, 1)
    assert np.array_equal(dut.depth_image_output_port().Eval(ctx).data[1:, :, 0], z)
    with pytest.raises(ValueError, match="dropout_probability"):
        DepthCameraNoise(dropout_probability=2.0)
    with pytest.raises(ValueError, match="default_seed"):
        DepthCameraNoise(default_seed=1.5)


@pytest.mark.parametrize("include_torso", [False, True])
def test_arm_controller_reaches_pose_in_closed_loop(include_torso):
    """Dynamic closed loop (PD actuators, gravity, SAP): a 6 cm / 10° move converges within
    2 mm and 1° (arm only, or arm and torso)."""
    from pydrake.math import RollPitchYaw, RotationMatrix

    from vhdrake.control.cartesian import pose_error

    s = Scenario()
    s.camera.enabled = False
    s.controller.include_torso = include_torso
    station = MakeVhStation(s)
    plant = station.plant()
    sim = Simulator(station)
    ctx = sim.get_mutable_context()
    pctx = plant.GetMyContextFromRoot(ctx)
    X0 = plant.GetFrameByName("right_tcp").CalcPoseInWorld(pctx)
    R = RotationMatrix(RollPitchYaw(0.0, 0.0, np.radians(10))).multiply(X0.rotation())
    target = RigidTransform(R, X0.translation() + [0.03, 0.04, -0.03])
    fix_station_inputs(station, ctx, X_WG_desired=target)
    sim.AdvanceTo(2.0)
    e = pose_error(plant.GetFrameByName("right_tcp").CalcPoseInWorld(pctx), target)
    assert np.linalg.norm(e[3:]) < 2e-3 and np.degrees(np.linalg.norm(e[:3])) < 1.0, e


def test_top_grasp_lifts_cylinder():
    """Approach from above (thumb pre-shaped), close fingers and thumb, lift 10 cm: the object
    comes along and the wrist F/T reads hand + object weight. (The commanded pose puts the
    palm box 4.6 cm into the cylinder: the arm stops ~3 cm short with the palm ~2 cm deep in
    the point contact, whose edge then pushes the cylinder's side. The kinematic hand, which
    does not enter the object, gives P(FC) = 0 there; see
    test_planned_grasp_executes_as_planned.)"""
    s = load_scenario(SCENARIO_DIR / "grasp_cylinder.yaml")
    s.camera.enabled = False
    s.object.params = {"radius": [0.025], "length": [0.12]}
    station = MakeVhStation(s)
    plant = station.plant()
    sim = Simulator(station)
    ctx = sim.get_mutable_context()
    pctx = plant.GetMyContextFromRoot(ctx)
    R = plant.GetFrameByName("right_tcp").CalcPoseInWorld(pctx).rotation()
    p_obj = np.array([0.551, -0.249, 0.85 + 0.06])
    grasp = RigidTransform(R, p_obj + R.matrix() @ np.array([0.02, 0.0, 0.03]))
    # The "thumb_in" pre-shape: the open thumb (9 cm out of the palm) would ram the table.
    fix_station_inputs(station, ctx, X_WG_desired=grasp, thumb_command=0.4)
    sim.AdvanceTo(1.0)
    fix_station_inputs(station, ctx, X_WG_desired=grasp, finger_command=1.0, thumb_command=1.0)
    sim.AdvanceTo(2.5)
    lift = RigidTransform(R, grasp.translation() + [0.0, 0.0, 0.10])
    fix_station_inputs(station, ctx, X_WG_desired=lift, finger_command=1.0, thumb_command=1.0)
    sim.AdvanceTo(3.5)
    z = plant.GetPositions(pctx, station.info.object_instance)[-1]
    assert z > p_obj[2] + 0.04, z
    w = station.GetOutputPort("wrist_ft.wrench").Eval(ctx)
    m_obj = station.info.object_model.mass
    m_hand = sum(
        plant.get_body(b).default_mass()
        for b in plant.GetBodyIndices(station.info.robot_instance)
        if plant.get_body(b).name().startswith("HandR_")
    )
    assert np.linalg.norm(w[:3]) == pytest.approx((m_hand + m_obj) * 9.81, rel=0.1)


def _hand_contacts(station, ctx, X_fix):
    """Drake contact points of the right hand on the object per kinematic link name
    (``index1``, …, ``palm``), mapped by X_fix (4, 4) into the object's initial pose."""
    plant = station.plant()
    out = {}
    cr = station.GetOutputPort("plant.contact_results").Eval(ctx)
    for i in range(cr.num_point_pair_contacts()):
        c = cr.point_pair_contact_info(i)
        names = {plant.get_body(c.bodyA_index()).name(), plant.get_body(c.bodyB_index()).name()}
        if "body" in names and len(names) == 2:
            link = (names - {"body"}).pop()
            if link.startswith("HandR_"):
                key = link.removeprefix("HandR_").removesuffix("_link").lower()
                p = X_fix[:3, :3] @ np.asarray(c.contact_point()) + X_fix[:3, 3]
                out.setdefault(key, []).append(p)
    return out


def test_planned_grasp_executes_as_planned(cylinder_side_grasp):
    """A kinematic candidate with P(FC) ≥ 0.8 (table included) executed on the station: the
    pre-shape is the tendon command (``fix_station_inputs(preshape=...)``), pre-grasp 9 cm
    back, grasp pose, close, lift 10 cm. The hand reaches the pose, the pre-shape matches the
    kinematic one, the fingertip contacts are where the kinematic closing puts them, and the
    cylinder is lifted."""
    from vhdrake.grasping.hand import HandModel
    from vhdrake.grasping.quality import force_closure_probabilities
    from vhdrake.grasping.sdf import MeshSdf
    from vhdrake.grasping.support import SupportPlane

    s = load_scenario(SCENARIO_DIR / "grasp_cylinder.yaml")
    s.camera.enabled = False
    station = MakeVhStation(s)
    plant = station.plant()
    sim = Simulator(station)
    ctx = sim.get_mutable_context()
    pctx = plant.GetMyContextFromRoot(ctx)
    body = station.info.object_body
    X_WO = plant.EvalBodyPoseInWorld(pctx, body).GetAsMatrix4()
    mesh_W = station.info.object_model.mesh.copy()
    mesh_W.apply_transform(X_WO)
    sdf = MeshSdf.from_mesh(mesh_W)
    hand = HandModel()
    table = SupportPlane.table(s.table.top_height)
    pre = (0.0, 0.0)
    X_OT = cylinder_side_grasp
    X_WT = X_WO @ X_OT
    assert (
        force_closure_probabilities(hand, sdf, X_WT, 16, rng=0, preshape=pre, support=table)[0]
        >= 0.8
    )
    back = X_WT.copy()
    back[:3, 3] -= 0.09 * X_WT[:3, 2]
    fix_station_inputs(station, ctx, X_WG_desired=RigidTransform(back), preshape=pre)
    sim.AdvanceTo(1.5)
    theta = np.array([plant.GetJointByName(n).get_angle(pctx) for n in hand.joint_names])
    # The free pre-shape: same tendon shortening; gravity on the thumb shifts ~10° between its
    # two joints (the kinematic table has no gravity).
    tendon = station.GetOutputPort("hand.tendon_state").Eval(ctx)
    assert tendon[2] == pytest.approx(pre[1], abs=0.01) and tendon[0] < 0.02
    assert np.max(np.abs(theta - hand.preshape_theta(pre)[0])) < np.radians(15)
    fix_station_inputs(station, ctx, X_WG_desired=RigidTransform(X_WT), preshape=pre)
    sim.AdvanceTo(2.5)
    X_reached = station.info.tcp_frame.CalcPoseInWorld(pctx).GetAsMatrix4()
    assert np.linalg.norm(X_reached[:3, 3] - X_WT[:3, 3]) < 0.01
    fix_station_inputs(
        station, ctx, X_WG_desired=RigidTransform(X_WT), finger_command=1.0, thumb_command=1.0
    )
    sim.AdvanceTo(4.0)
    X_fix = X_WO @ np.linalg.inv(plant.EvalBodyPoseInWorld(pctx, body).GetAsMatrix4())
    drake = _hand_contacts(station, ctx, X_fix)
    res = hand.close(sdf, X_fix @ X_reached, preshape=pre, support=table)
    kin = {res.links[i]: res.points[0, i] for i in np.flatnonzero(res.mask[0])}
    tips = [k for k in kin if k.endswith("3")]
    assert len(tips) >= 2
    for k in tips:  # every kinematic fingertip contact has a Drake contact within 12 mm
        assert k in drake, (k, sorted(drake))
        assert np.min(np.linalg.norm(np.array(drake[k]) - kin[k], axis=1)) < 0.012, k
    lift = X_WT.copy()
    lift[2, 3] += 0.10
    fix_station_inputs(
        station, ctx, X_WG_desired=RigidTransform(lift), finger_command=1.0, thumb_command=1.0
    )
    sim.AdvanceTo(5.2)
    assert plant.EvalBodyPoseInWorld(pctx, body).translation()[2] > X_WO[2, 3] + 0.07
