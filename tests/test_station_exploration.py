"""Stage S2 on the station: targets are on the unseen side and reachable, the dynamic touch
agrees with its geometric version (same fingertips, same line), unreachable targets are
rejected, the app runs one touch, bad inputs raise."""

import dataclasses
import json

import numpy as np
import pytest

from vhdrake.control.reach import ReachCone, closest_direction_in_cone
from vhdrake.exploration.geometric_touch import geometric_touch, sweep_spheres
from vhdrake.exploration.reachable_touch import plan_reachable_touch
from vhdrake.exploration.visuo_haptic import TouchPlanParams
from vhdrake.robot.fingertips import hand_spheres
from vhdrake.station import SCENARIO_DIR, load_scenario
from vhdrake.station.touch_exploration import StationExploration
from vhdrake.surface.estimate import GpisEstimate
from vhdrake.systems.supervisors.touch_supervisor import TouchSupervisorParams

DEFAULT = str(SCENARIO_DIR / "default.yaml")


@pytest.fixture(scope="module")
def default_s2():
    return StationExploration(load_scenario(filename=DEFAULT))


@pytest.fixture(scope="module")
def mustard_run():
    scenario = load_scenario(filename=DEFAULT)
    scenario.object.name, scenario.object.params = "006_mustard_bottle", {}
    scenario.object.collision = "convex_hull"
    s2 = StationExploration(scenario)
    result = s2.run(1, max_time=30.0)
    return s2, result, s2.geometric_touches(result)


def test_first_target_is_on_the_unseen_side(mustard_run):
    s2, result, geos = mustard_run
    (points, _), plan, geo = result.visual, result.plans[0], geos[0]
    assert geo is not None, "the geometric touch from the planned start missed the object"
    camera = s2.station.GetSubsystemByName("plant").GetFrameByName("head_camera")
    p_WC = camera.CalcPoseInWorld(camera.GetParentPlant().CreateDefaultContext()).translation()
    to_camera = (p_WC - plan.target) / np.linalg.norm(p_WC - plan.target)
    nearest = np.min(np.linalg.norm(points - plan.target, axis=1))
    print(f"first target {plan.target.round(3)}, estimated normal {plan.normal.round(2)}")
    print(f"cosine to the camera {plan.normal @ to_camera:.2f}, nearest visual point {nearest:.3f}")
    # The target faces away from the camera (at most grazing it) and lies off the cloud.
    assert plan.normal @ to_camera <= s2.supervisor.params.plan.max_view_cos
    assert geo.contact.n_W @ to_camera < 0.05  # so does the touched surface
    assert nearest > 0.02


def _agreement(s2, result, geos):
    """Distance (m) of the first contact to its geometric version, and the finger that led."""
    assert len(result.contacts) == 1, result.reason
    record, geo = result.touches[-1], geos[-1]
    assert record.contact is not None and geo is not None
    tips, part = s2.supervisor.fingertips, s2.supervisor.touching_part
    # For the record: the kinematic (unsagged) hand, and the middle fingertip alone.
    offsets, radii = hand_spheres(tips, part, record.X_WG.rotation())
    kinematic = sweep_spheres(
        s2.station.info.object_model, result.X_WO, record.plan.start, record.plan.direction, 0.12,
        radii, offsets,
    )  # fmt: skip
    middle = geometric_touch(
        s2.station.info.object_model, result.X_WO, record.plan.start, record.plan.direction, 0.12,
        part.radius,
    )  # fmt: skip
    for name, c in (("kinematic hand", kinematic and kinematic.contact), ("middle", middle)):
        if c is not None:
            print(f"  {name} only: {1000 * np.linalg.norm(c.p_W - record.contact.p_W):.1f} mm")
    return np.linalg.norm(record.contact.p_W - geo.contact.p_W), tips[geo.sphere].body


def test_station_touch_matches_the_geometric_touch(mustard_run):
    error, finger = _agreement(*mustard_run)
    print(f"mustard: dynamic vs geometric touch {1000 * error:.1f} mm, led by {finger}")
    assert error < 0.005


def test_loop_once_touches_the_default_box(run_app, tmp_path):
    out = json.loads(run_app("apps/explore_station.py", "--loop_once", "--max_time", "30"))
    print(json.dumps(out))
    assert len(out["contacts"]) >= 1, out["reason"]
    touch = next(t for t in out["touches"] if t["contact"] is not None)
    print(f"box: agreement {touch['agreement_mm']} mm, led by {touch['geometric_finger']}")
    assert touch["agreement_mm"] < 5.0


def test_loop_once_with_priors_feeds_the_free_space(run_app):
    args = ("apps/explore_station.py", "--loop_once", "--max_time", "30", "--priors")
    out = json.loads(run_app(*args))
    print(json.dumps(out))
    assert out["priors"] and out["free_points"] > 50, out
    assert len(out["contacts"]) >= 1, out["reason"]
    assert out["rmse_mm"] is not None and out["rmse_mm"] < 15.0


def test_closest_direction_in_cone_is_exact():
    rng = np.random.default_rng(0)
    u = rng.normal(size=(50, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    caps = [([0.0, 0.0, -1.0], -0.35), ([1.0, 0.0, 0.0], 0.4)]
    d = closest_direction_in_cone(u, caps)
    samples = rng.normal(size=(100000, 3))
    samples /= np.linalg.norm(samples, axis=1, keepdims=True)
    inside = (samples[:, 2] <= 0.35) & (samples[:, 0] >= 0.4)
    best = np.max(u @ samples[inside].T, axis=1)
    assert np.all(d[:, 2] <= 0.35 + 1e-9) and np.all(d[:, 0] >= 0.4 - 1e-9)
    assert np.all(np.sum(d * u, axis=1) >= best - 1e-9)
    # Disjoint caps: no direction.
    assert np.all(np.isnan(closest_direction_in_cone(u[:1], [([1, 0, 0], 0.5), ([-1, 0, 0], 0.5)])))


def test_unreachable_targets_are_rejected(default_s2):
    reach = default_s2.supervisor.reach
    x, y = default_s2.scenario.object.xy
    # The far face of the box seen from the robot: only fingers pointing back at the robot
    # would touch it within the cone's obliquity.
    target = np.array([x + 0.03, y, 0.9])
    _, feasible = reach.approach(target[None], [[1.0, 0.0, 0.0]])
    assert not feasible[0]
    # A side face: touched obliquely, the fingers pointing down and inward.
    d, feasible = reach.approach(target[None], [[0.0, -1.0, 0.0]])
    assert feasible[0] and d[0, 2] < 0 and d[0, 1] > 0
    # Out of the arm's reach: IK fails.
    assert reach.solve([1.6, -0.2, 0.93], [1.0, 0.0, 0.0]) is None


def test_bad_inputs(default_s2):
    with pytest.raises(ValueError, match="TouchSupervisorParams.num_touches: expected ≥ 0"):
        TouchSupervisorParams(num_touches=-1)
    with pytest.raises(ValueError, match="TouchSupervisorParams.ik_replans: expected ≥ 0"):
        TouchSupervisorParams(ik_replans=-1)
    with pytest.raises(ValueError, match="num_touches"):
        default_s2.run(-1)
    with pytest.raises(ValueError, match="max_obliquity"):
        ReachCone(max_obliquity=np.pi / 2)
    with pytest.raises(ValueError, match="camera"):
        StationExploration(load_scenario(text="camera:\n  enabled: false\n"))
    with pytest.raises(ValueError, match="estimate: empty"):
        plan_reachable_touch(
            GpisEstimate(),
            np.empty((0, 3)),
            np.empty((0, 3)),
            np.zeros(3),
            np.eye(3),
            TouchPlanParams(),
            default_s2.supervisor.reach,
        )


def test_touch_attempts_are_capped():
    assert TouchSupervisorParams().attempts(1) == 3 and TouchSupervisorParams().attempts(5) == 7
    assert TouchSupervisorParams(max_attempts=10).attempts(1) == 10
    for bad in (0, 2.5, True):
        with pytest.raises(ValueError, match="max_attempts"):
            TouchSupervisorParams(max_attempts=bad)


def test_targets_rejected_by_ik_are_replanned_around():
    # The default box moved 3 cm closer and 10 cm to the robot's left: its best-rated target
    # fails IK; with one plan per round, the supervisor stops at once without replanning and
    # goes on to another target with it.
    scenario = load_scenario(filename=DEFAULT, text="object:\n  xy: [0.62, -0.05]\n")
    plan = dataclasses.replace(TouchSupervisorParams().plan, max_plans=1)
    for replans, reason in ((0, "no target"), (5, "time out")):
        params = TouchSupervisorParams(plan=plan, ik_replans=replans)
        result = StationExploration(scenario, params).run(1, max_time=0.3)
        print(f"ik_replans={replans}: {result.reason}, {len(result.unreachable)} rejected")
        assert result.reason.startswith(reason) and len(result.unreachable) >= 1
        assert len(result.plans) == (0 if replans == 0 else 1)


def test_supervisor_alone_looks_then_stops_after_zero_touches():
    from pydrake.common.value import AbstractValue
    from pydrake.math import RigidTransform
    from pydrake.systems.analysis import Simulator

    from vhdrake.perception.object_cloud import make_point_cloud
    from vhdrake.station import MakeVhStation
    from vhdrake.systems.supervisors.touch_supervisor import TouchSupervisor

    scenario = load_scenario(filename=DEFAULT)
    scenario.camera.enabled = False
    station = MakeVhStation(scenario)
    plant = station.plant()
    dut = TouchSupervisor(plant, station.scene_graph(), scenario.robot, support_z=0.85)
    context = dut.CreateDefaultContext()
    plant_context = plant.CreateDefaultContext()
    X_WG0 = plant.GetFrameByName("right_tcp").CalcPoseInWorld(plant_context)
    dut.visual_cloud_input_port().FixValue(
        context, AbstractValue.Make(make_point_cloud(np.empty((0, 3)), np.empty((0, 3))))
    )
    dut.camera_pose_input_port().FixValue(context, RigidTransform([0.0, 0.0, 1.6]))
    dut.estimate_input_port().FixValue(context, GpisEstimate())
    dut.contacts_input_port().FixValue(context, AbstractValue.Make([]))
    dut.body_poses_input_port().FixValue(
        context, AbstractValue.Make(list(plant.get_body_poses_output_port().Eval(plant_context)))
    )
    dut.plant_state_input_port().FixValue(context, plant.GetPositionsAndVelocities(plant_context))
    sim = Simulator(dut, context)
    sim.AdvanceTo(0.05)
    status = dut.status_output_port().Eval(context)
    assert status.mode == "look"  # no cloud yet: it waits and holds the nominal pose
    assert dut.armed_output_port().Eval(context)[0] == 0.0
    assert dut.X_WG_desired_output_port().Eval(context).IsNearlyEqualTo(X_WG0, 1e-12)
    rng = np.random.default_rng(0)
    n = rng.normal(size=(50, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    cloud = make_point_cloud([0.65, -0.15, 0.9] + 0.03 * n, n)
    dut.visual_cloud_input_port().FixValue(context, AbstractValue.Make(cloud))
    dut.set_num_touches(context, 0)
    sim.AdvanceTo(0.1)
    status = dut.status_output_port().Eval(context)
    assert status.mode == "done" and status.reason == "touches done" and not status.plans
    np.testing.assert_allclose(status.viewpoint, [0.0, 0.0, 1.6])
    assert dut.latched_cloud_output_port().Eval(context).size() == 50
    # The planning seed is a context parameter (default params.seed), checked when set.
    assert dut.seed(context) == dut.params.seed == 0
    dut.set_seed(context, 7)
    assert dut.seed(context) == 7 and dut.seed(dut.CreateDefaultContext()) == 0
    with pytest.raises(ValueError, match="seed"):
        dut.set_seed(context, 1.5)


def test_supervisor_latches_the_depth_view_with_the_cloud():
    from pydrake.common.value import AbstractValue
    from pydrake.math import RigidTransform
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.sensors import ImageDepth32F

    from vhdrake.perception.object_cloud import make_point_cloud
    from vhdrake.station import MakeVhStation
    from vhdrake.systems.supervisors.touch_supervisor import TouchSupervisor

    scenario = load_scenario(filename=DEFAULT)
    scenario.camera.enabled = False
    station = MakeVhStation(scenario)
    plant = station.plant()
    K = np.array([[10.0, 0.0, 3.5], [0.0, 10.0, 2.5], [0.0, 0.0, 1.0]])
    dut = TouchSupervisor(plant, station.scene_graph(), scenario.robot, camera_K=K)
    context = dut.CreateDefaultContext()
    plant_context = plant.CreateDefaultContext()
    n = np.tile([0.0, 0.0, 1.0], (20, 1))
    cloud = make_point_cloud(
        [0.65, -0.15, 0.9] + 0.01 * np.random.default_rng(0).random((20, 3)), n
    )
    dut.visual_cloud_input_port().FixValue(context, AbstractValue.Make(cloud))
    dut.camera_pose_input_port().FixValue(context, RigidTransform([0.0, 0.0, 1.6]))
    image = ImageDepth32F(8, 6)
    image.mutable_data[:] = 0.7
    dut.depth_image_input_port().FixValue(context, image)
    dut.estimate_input_port().FixValue(context, GpisEstimate())
    dut.contacts_input_port().FixValue(context, AbstractValue.Make([]))
    dut.body_poses_input_port().FixValue(
        context, AbstractValue.Make(list(plant.get_body_poses_output_port().Eval(plant_context)))
    )
    dut.plant_state_input_port().FixValue(context, plant.GetPositionsAndVelocities(plant_context))
    dut.set_num_touches(context, 0)
    Simulator(dut, context).AdvanceTo(0.05)
    status = dut.status_output_port().Eval(context)
    assert status.mode == "done"
    view = status.view
    assert view is not None and view.depth.shape == (6, 8)
    np.testing.assert_allclose(view.depth, 0.7)
    np.testing.assert_allclose(view.K, K)
    np.testing.assert_allclose(view.camera_position, [0.0, 0.0, 1.6])
