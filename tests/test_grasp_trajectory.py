"""Grasp trajectory: the key-point table and its evaluation (pure), the CoordinatedGraspTrajectory
system alone, and one coordinated grasp lifting a cylinder on the station."""

import dataclasses

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource

from vhdrake.control.grasp_trajectory import (
    COORDINATED_KEY_POINTS,
    NAIVE_KEY_POINTS,
    GraspKeyPoints,
    grasp_trajectory_at,
)
from vhdrake.systems.controllers.coordinated_grasp_trajectory import CoordinatedGraspTrajectory

X_WG = RigidTransform(RollPitchYaw(0.3, -1.1, 0.7), [0.55, -0.25, 0.92])
# The formula tests pitch every grasp (X_WG above is an oblique one).
PITCH_ALL = dataclasses.replace(COORDINATED_KEY_POINTS, pitch_cone=None)


def _angle(Ra: RotationMatrix, Rb: RotationMatrix) -> float:
    return float(Ra.inverse().multiply(Rb).ToAngleAxis().angle())


def _expected_pose(kp: GraspKeyPoints, k: int) -> np.ndarray:
    """Key point k's TCP pose, from the documented formula in plain numpy (4, 4)."""
    back = kp.advance[-1] - kp.advance[k]
    phi = kp.pitch[-1] - kp.pitch[k]
    Ry = np.array([[np.cos(phi), 0, np.sin(phi)], [0, 1, 0], [-np.sin(phi), 0, np.cos(phi)]])
    G = X_WG.GetAsMatrix4()
    c = np.array(kp.pivot)  # the pitch turns about the wrist, in G
    X = np.eye(4)
    X[:3, :3] = G[:3, :3] @ Ry
    X[:3, 3] = G[:3, 3] + G[:3, :3] @ (c - Ry @ c) - back * X[:3, 2]
    return X


def test_coordinated_key_points_follow_the_thesis_figure():
    kp = COORDINATED_KEY_POINTS
    assert kp.num_key_points == 10 and np.allclose(kp.times, np.arange(10) * 0.5)
    f, th = np.array(kp.finger), np.array(kp.thumb)
    assert np.all(np.diff(f) >= 0) and f[8] == pytest.approx(0.5) and f[-1] == 1.0
    assert np.all(th[:9] <= 0.2 + 1e-12) and th[8] == pytest.approx(0.2) and th[-1] == 1.0
    t = np.array(kp.times)
    moving = np.abs(np.diff(kp.advance)) + np.abs(np.diff(kp.pitch)) > 0
    assert np.all((t[:-1][moving] >= 3.0) & (t[1:][moving] <= 4.0))  # lowers between 3 and 4 s
    assert np.degrees(kp.pitch_total) == pytest.approx(25.0)
    assert kp.advance_total == pytest.approx(0.04) and kp.lift_height == pytest.approx(0.10)
    assert kp.closing_end == 4.5 and kp.lift_end == kp.duration == pytest.approx(5.5)


@pytest.mark.parametrize("kp", [PITCH_ALL, NAIVE_KEY_POINTS], ids=["coord", "naive"])
def test_key_points_are_hit_at_their_times_and_the_end_is_the_grasp_pose(kp):
    for k, t in enumerate(kp.times):
        s = grasp_trajectory_at(kp, X_WG, t)
        assert s.finger_command == pytest.approx(kp.finger[k], abs=1e-12)
        assert s.thumb_command == pytest.approx(kp.thumb[k], abs=1e-12)
        assert np.allclose(s.X_WD.GetAsMatrix4(), _expected_pose(kp, k), atol=1e-12), k
    # Exactly the rated grasp pose at the last key point (no round-off).
    end = grasp_trajectory_at(kp, X_WG, kp.closing_end).X_WD
    assert np.array_equal(end.GetAsMatrix4(), X_WG.GetAsMatrix4())
    # A 4x4 matrix is the same as a RigidTransform.
    a = grasp_trajectory_at(kp, X_WG.GetAsMatrix4(), 0.7).X_WD.GetAsMatrix4()
    assert np.allclose(a, grasp_trajectory_at(kp, X_WG, 0.7).X_WD.GetAsMatrix4(), atol=1e-14)


def test_start_pose_is_backed_off_and_pitched_back_about_y():
    """At t ≤ 0 the TCP is 4 cm back along the pitched approach and turned 25° about +y_G,
    i.e. the fingers (x_G) point away from the palm side (−z_G): during the closing they turn
    back towards +z_G, the sense in which the fingers close."""
    kp = PITCH_ALL
    X0 = grasp_trajectory_at(kp, X_WG, 0.0).X_WD
    assert np.array_equal(
        grasp_trajectory_at(kp, X_WG, -3.0).X_WD.GetAsMatrix4(), X0.GetAsMatrix4()
    )
    X_G0 = X_WG.inverse().multiply(X0)
    assert _angle(X_G0.rotation(), RotationMatrix()) == pytest.approx(np.radians(25))
    x_fingers = X_G0.rotation().matrix()[:, 0]
    assert np.allclose(x_fingers, [np.cos(np.radians(25)), 0, -np.sin(np.radians(25))])
    assert np.allclose(X_G0.rotation().matrix()[:, 1], [0, 1, 0])  # about y_G
    # Backed off along its own (pitched) approach, the pivot is the grasp TCP origin.
    assert np.allclose(X_G0.translation(), -0.04 * X_G0.rotation().matrix()[:, 2])
    s0 = grasp_trajectory_at(kp, X_WG, 0.0)
    assert s0.finger_command == 0.0 and s0.thumb_command == 0.0


def test_only_top_grasps_pitch_by_default():
    """The default pitch cone (60° about straight down): a top grasp starts pitched, the
    oblique X_WG and a side grasp only back off along their approach."""
    kp = COORDINATED_KEY_POINTS
    top = RigidTransform(RotationMatrix.MakeXRotation(np.pi), [0.55, -0.25, 0.95])  # z_G down
    side = RigidTransform(RotationMatrix.MakeYRotation(np.pi / 2), [0.55, -0.25, 0.92])
    assert kp.pitches(top) and not kp.pitches(side) and not kp.pitches(X_WG)
    X0 = top.inverse().multiply(grasp_trajectory_at(kp, top, 0.0).X_WD)
    assert _angle(X0.rotation(), RotationMatrix()) == pytest.approx(np.radians(25))
    for X in (side, X_WG):
        X0 = X.inverse().multiply(grasp_trajectory_at(kp, X, 0.0).X_WD)
        assert _angle(X0.rotation(), RotationMatrix()) == pytest.approx(0.0, abs=1e-12)
        assert np.allclose(X0.translation(), [0.0, 0.0, -0.04])
    with pytest.raises(ValueError, match="pitch_cone"):
        dataclasses.replace(kp, pitch_cone=-1.0)


def test_trajectory_is_continuous():
    """Dense sampling across all key points and the lift: bounded steps of pose and commands."""
    for kp in (PITCH_ALL, NAIVE_KEY_POINTS):
        ts = np.linspace(-0.5, kp.lift_end + 0.5, 20001)
        dt = ts[1] - ts[0]
        samples = [grasp_trajectory_at(kp, X_WG, t) for t in ts]
        p = np.array([s.X_WD.translation() for s in samples])
        dp = np.linalg.norm(np.diff(p, axis=0), axis=1)
        dR = [
            _angle(a.X_WD.rotation(), b.X_WD.rotation())
            for a, b in zip(samples[:-1], samples[1:], strict=True)
        ]
        cmd = np.array([[s.finger_command, s.thumb_command] for s in samples])
        # Bounds: 0.1 m/s (lift), 0.5 rad/s (12.5° in 0.5 s), 20/s (the naive 50 ms step).
        assert dp.max() < 0.11 * dt + 1e-12, dp.max()
        assert max(dR) < 0.5 * dt, max(dR)
        assert np.abs(np.diff(cmd, axis=0)).max() < 20.5 * dt


def test_lift_height_is_a_parameter_along_world_z():
    for h in (0.03, 0.10):
        kp = GraspKeyPoints.coordinated(lift_height=h, lift_duration=2.0)
        assert kp.lift_end == pytest.approx(6.5)
        for t, frac in ((kp.closing_end + 1.0, 0.5), (kp.lift_end, 1.0), (kp.lift_end + 5, 1.0)):
            s = grasp_trajectory_at(kp, X_WG, t)
            assert np.allclose(s.X_WD.translation(), X_WG.translation() + [0, 0, frac * h])
            assert _angle(s.X_WD.rotation(), X_WG.rotation()) < 1e-12
            assert s.finger_command == 1.0 and s.thumb_command == 1.0


def test_naive_closes_at_once_at_the_grasp_pose():
    kp = NAIVE_KEY_POINTS
    assert kp.closing_end == 1.5 and kp.advance_total == 0 and kp.pitch_total == 0
    s0 = grasp_trajectory_at(kp, X_WG, 0.0)
    assert s0.finger_command == 0.0 and s0.thumb_command == 0.0  # open before the start
    for t in (0.05, 0.7, 1.5):
        s = grasp_trajectory_at(kp, X_WG, t)
        assert s.finger_command == 1.0 and s.thumb_command == 1.0
        assert np.array_equal(s.X_WD.GetAsMatrix4(), X_WG.GetAsMatrix4())
    up = grasp_trajectory_at(kp, X_WG, 2.5).X_WD.translation()
    assert np.allclose(up, X_WG.translation() + [0, 0, 0.10])


def test_preshape_is_a_lower_bound_on_the_commands():
    kp = GraspKeyPoints.coordinated(preshape=(0.1, 0.4))
    assert min(kp.finger) == pytest.approx(0.1) and min(kp.thumb) == pytest.approx(0.4)
    assert kp.finger[-1] == kp.thumb[-1] == 1.0 and kp.pitch == COORDINATED_KEY_POINTS.pitch
    naive = GraspKeyPoints.naive(preshape=(0.0, 0.4))
    assert naive.thumb[0] == pytest.approx(0.4) and naive.finger[0] == 0.0


@pytest.mark.parametrize(
    "change, match",
    [
        ({"times": (0.0, 1.0, 1.0)}, "times.*increasing"),
        ({"times": (0.5, 1.0, 1.5)}, r"times\[0\]"),
        ({"finger": (0.0, 1.2, 1.0)}, r"finger.*\[0, 1\]"),
        ({"thumb": (-0.1, 1.0, 1.0)}, "thumb"),
        ({"advance": (0.0, np.nan, 0.0)}, "advance.*finite"),
        ({"pitch": (0.0, 0.0)}, "pitch.*3 values"),
        ({"lift_height": -0.01}, "lift_height"),
        ({"lift_duration": 0.0}, "lift_duration"),
        ({"times": "abc"}, "times"),
    ],
)
def test_bad_key_points_raise_naming_the_field(change, match):
    with pytest.raises(ValueError, match=match):
        dataclasses.replace(NAIVE_KEY_POINTS, **change)


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match="X_WG"):
        grasp_trajectory_at(NAIVE_KEY_POINTS, np.eye(3), 0.0)
    bad = np.eye(4)
    bad[0, 0] = 2.0
    with pytest.raises(ValueError, match="X_WG"):
        grasp_trajectory_at(NAIVE_KEY_POINTS, bad, 0.0)
    with pytest.raises(ValueError, match="t:"):
        grasp_trajectory_at(NAIVE_KEY_POINTS, X_WG, np.nan)
    with pytest.raises(ValueError, match="preshape"):
        GraspKeyPoints.coordinated(preshape=(0.5, 1.5))
    with pytest.raises(ValueError, match="close_time"):
        GraspKeyPoints.naive(close_time=0.01)
    with pytest.raises(ValueError, match="period"):
        CoordinatedGraspTrajectory(period=0.0)
    with pytest.raises(ValueError, match="key_points"):
        CoordinatedGraspTrajectory(key_points="coordinated")


def test_system_latches_the_start_and_plays_the_trajectory():
    dut = CoordinatedGraspTrajectory()
    kp = dut.key_points
    assert kp == COORDINATED_KEY_POINTS
    ctx = dut.CreateDefaultContext()
    dut.X_WG_grasp_input_port().FixValue(ctx, AbstractValue.Make(X_WG))
    dut.start_input_port().FixValue(ctx, [0.0])

    def outputs():
        return (
            dut.X_WG_desired_output_port().Eval(ctx).GetAsMatrix4(),
            dut.finger_command_output_port().Eval(ctx)[0],
            dut.thumb_command_output_port().Eval(ctx)[0],
            dut.done_output_port().Eval(ctx)[0],
        )

    def expected(t, X=X_WG):
        s = grasp_trajectory_at(kp, X, t)
        return s.X_WD.GetAsMatrix4(), s.finger_command, s.thumb_command

    sim = Simulator(dut, ctx)
    sim.AdvanceTo(0.3)
    assert dut.start_time(ctx) is None
    X, f, th, done = outputs()
    assert np.allclose(X, expected(0.0)[0], atol=1e-12) and (f, th, done) == (0.0, 0.0, 0.0)
    # Before the start the output follows the current grasp input.
    other = RigidTransform(X_WG.rotation(), X_WG.translation() + [0.1, 0, 0])
    dut.X_WG_grasp_input_port().FixValue(ctx, AbstractValue.Make(other))
    assert np.allclose(outputs()[0], expected(0.0, other)[0], atol=1e-12)
    dut.X_WG_grasp_input_port().FixValue(ctx, AbstractValue.Make(X_WG))
    dut.start_input_port().FixValue(ctx, [1.0])
    sim.AdvanceTo(0.305)
    t0 = dut.start_time(ctx)
    assert t0 == pytest.approx(0.3, abs=1e-9)  # the first update with start > 0.5
    # Later input changes are ignored: the grasp pose and the start are latched.
    dut.X_WG_grasp_input_port().FixValue(ctx, AbstractValue.Make(other))
    dut.start_input_port().FixValue(ctx, [0.0])
    for dt in (0.25, 1.0, 3.3, 3.75, 4.2, 4.5, 5.0, 5.49, 5.5, 6.3):
        sim.AdvanceTo(t0 + dt)
        X, f, th, done = outputs()
        X_e, f_e, th_e = expected(dt)
        assert np.allclose(X, X_e, atol=1e-12), dt
        assert f == pytest.approx(f_e, abs=1e-12) and th == pytest.approx(th_e, abs=1e-12)
        assert done == (1.0 if dt >= kp.lift_end else 0.0), dt
    assert dut.start_time(ctx) == t0


def test_system_applies_the_preshape_input_as_a_lower_bound():
    dut = CoordinatedGraspTrajectory(GraspKeyPoints.naive())
    ctx = dut.CreateDefaultContext()
    dut.X_WG_grasp_input_port().FixValue(ctx, AbstractValue.Make(X_WG))
    dut.start_input_port().FixValue(ctx, [1.0])
    dut.preshape_input_port().FixValue(ctx, [0.2, 0.4])
    assert dut.finger_command_output_port().Eval(ctx)[0] == pytest.approx(0.2)
    assert dut.thumb_command_output_port().Eval(ctx)[0] == pytest.approx(0.4)
    sim = Simulator(dut, ctx)
    sim.AdvanceTo(0.02)  # started at t = 0 with the pre-shape latched
    dut.preshape_input_port().FixValue(ctx, [0.0, 0.0])
    expected = grasp_trajectory_at(GraspKeyPoints.naive(preshape=(0.2, 0.4)), X_WG, 0.02)
    assert dut.start_time(ctx) == 0.0
    assert dut.thumb_command_output_port().Eval(ctx)[0] == pytest.approx(expected.thumb_command)
    assert expected.thumb_command > grasp_trajectory_at(NAIVE_KEY_POINTS, X_WG, 0.02).thumb_command
    fresh = dut.CreateDefaultContext()
    dut.X_WG_grasp_input_port().FixValue(fresh, AbstractValue.Make(X_WG))
    dut.preshape_input_port().FixValue(fresh, [0.0, 2.0])
    with pytest.raises(ValueError, match="preshape"):
        dut.thumb_command_output_port().Eval(fresh)


def test_pitch_scale_scales_the_start_pose_pitch():
    """Half the pitch starts the hand 12.5° back, none keeps the grasp orientation (backed
    off along the approach only); the end is the grasp pose either way."""
    top = RigidTransform(RotationMatrix.MakeXRotation(np.pi), [0.55, -0.25, 0.95])
    kp = COORDINATED_KEY_POINTS
    assert kp.with_pitch_scale(1.0) is kp
    for scale, deg in ((0.5, 12.5), (0.0, 0.0)):
        scaled = kp.with_pitch_scale(scale)
        assert scaled.advance == kp.advance and scaled.finger == kp.finger
        X0 = top.inverse().multiply(grasp_trajectory_at(scaled, top, 0.0).X_WD)
        assert np.degrees(_angle(X0.rotation(), RotationMatrix())) == pytest.approx(deg)
        end = grasp_trajectory_at(scaled, top, scaled.closing_end).X_WD
        assert end.IsExactlyEqualTo(top)
    for bad in (-0.1, 1.5, float("nan"), "half"):
        with pytest.raises(ValueError, match="pitch scale"):
            kp.with_pitch_scale(bad)


def test_system_latches_the_pitch_scale_input():
    top = RigidTransform(RotationMatrix.MakeXRotation(np.pi), [0.55, -0.25, 0.95])
    dut = CoordinatedGraspTrajectory()
    ctx = dut.CreateDefaultContext()
    dut.X_WG_grasp_input_port().FixValue(ctx, AbstractValue.Make(top))
    dut.start_input_port().FixValue(ctx, [0.0])
    full = dut.X_WG_desired_output_port().Eval(ctx)
    assert full.IsNearlyEqualTo(grasp_trajectory_at(COORDINATED_KEY_POINTS, top, 0.0).X_WD, 1e-12)
    dut.pitch_scale_input_port().FixValue(ctx, [0.0])
    flat = grasp_trajectory_at(COORDINATED_KEY_POINTS.with_pitch_scale(0.0), top, 0.0).X_WD
    assert dut.X_WG_desired_output_port().Eval(ctx).IsNearlyEqualTo(flat, 1e-12)
    dut.start_input_port().FixValue(ctx, [1.0])
    sim = Simulator(dut, ctx)
    sim.AdvanceTo(1.0)  # started at t = 0 without pitch; a later input changes nothing
    dut.pitch_scale_input_port().FixValue(ctx, [1.0])
    X = dut.X_WG_desired_output_port().Eval(ctx)
    expected = grasp_trajectory_at(COORDINATED_KEY_POINTS.with_pitch_scale(0.0), top, 1.0).X_WD
    assert X.IsNearlyEqualTo(expected, 1e-12)


_PRESHAPE = (0.0, 0.0)


def test_coordinated_grasp_lifts_cylinder_on_station(cylinder_side_grasp):
    """The coordinated trajectory (thesis key points, the candidate's pre-shape as the lower
    bound of the commands) lifts the cylinder 10 cm; its P(FC) is checked again."""
    from vhdrake.grasping.hand import HandModel
    from vhdrake.grasping.quality import force_closure_probabilities
    from vhdrake.grasping.sdf import MeshSdf
    from vhdrake.grasping.support import SupportPlane
    from vhdrake.station import SCENARIO_DIR, MakeVhStation, load_scenario

    s = load_scenario(SCENARIO_DIR / "grasp_cylinder.yaml")
    s.camera.enabled = False
    builder = DiagramBuilder()
    station = builder.AddSystem(MakeVhStation(s))
    plant, body = station.plant(), station.info.object_body
    X_WO = plant.EvalBodyPoseInWorld(plant.CreateDefaultContext(), body).GetAsMatrix4()
    X_WT = X_WO @ cylinder_side_grasp
    mesh_W = station.info.object_model.mesh.copy()
    mesh_W.apply_transform(X_WO)
    p_fc = force_closure_probabilities(
        HandModel(),
        MeshSdf.from_mesh(mesh_W),
        X_WT,
        16,
        rng=0,
        preshape=_PRESHAPE,
        support=SupportPlane.table(s.table.top_height),
    )[0]
    assert p_fc >= 0.8

    traj = builder.AddSystem(CoordinatedGraspTrajectory())
    grasp = builder.AddSystem(ConstantValueSource(AbstractValue.Make(RigidTransform(X_WT))))
    builder.Connect(grasp.get_output_port(), traj.X_WG_grasp_input_port())
    builder.Connect(traj.X_WG_desired_output_port(), station.GetInputPort("arm.X_WG_desired"))
    builder.Connect(traj.finger_command_output_port(), station.GetInputPort("hand.finger_command"))
    builder.Connect(traj.thumb_command_output_port(), station.GetInputPort("hand.thumb_command"))
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    tctx, pctx = traj.GetMyContextFromRoot(ctx), plant.GetMyContextFromRoot(ctx)
    kp = traj.key_points.with_preshape(_PRESHAPE)
    tcp = station.info.tcp_frame

    traj.preshape_input_port().FixValue(tctx, _PRESHAPE)
    traj.start_input_port().FixValue(tctx, [0.0])
    sim.AdvanceTo(1.5)  # the arm goes to the start pose (backed off, pitched back)
    X_start = grasp_trajectory_at(kp, X_WT, 0.0).X_WD
    assert np.linalg.norm(tcp.CalcPoseInWorld(pctx).translation() - X_start.translation()) < 0.005
    p_O0 = plant.EvalBodyPoseInWorld(pctx, body).translation()
    assert np.linalg.norm(p_O0 - X_WO[:3, 3]) < 0.005  # not bumped on the way
    traj.start_input_port().FixValue(tctx, [1.0])
    sim.AdvanceTo(1.5 + kp.closing_end + 0.01)
    t0 = traj.start_time(tctx)
    assert t0 == pytest.approx(1.5, abs=0.011)
    X_closed = tcp.CalcPoseInWorld(pctx)
    assert np.linalg.norm(X_closed.translation() - X_WT[:3, 3]) < 0.01
    sim.AdvanceTo(t0 + kp.lift_end + 0.5)
    assert traj.done_output_port().Eval(tctx)[0] == 1.0
    p_O = plant.EvalBodyPoseInWorld(pctx, body).translation()
    rise_hand = tcp.CalcPoseInWorld(pctx).translation()[2] - X_closed.translation()[2]
    assert p_O[2] > p_O0[2] + 0.05, p_O - p_O0
    assert abs((p_O[2] - p_O0[2]) - rise_hand) < 0.02  # it came along with the hand
