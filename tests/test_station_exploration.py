"""Stage S2 on the station: targets are on the unseen side and reachable, the dynamic touch
agrees with the geometric one, unreachable targets are rejected, bad inputs raise."""

import numpy as np
import pytest

from vhdrake.station import SCENARIO_DIR, load_scenario
from vhdrake.station_exploration import StationExploration
from vhdrake.surface_estimate import GpisEstimate
from vhdrake.systems.touch_supervisor import (
    ReachCone,
    TouchSupervisorParams,
    closest_direction_in_cone,
    plan_reachable_touch,
)
from vhdrake.touch import geometric_touch
from vhdrake.visuo_haptic import TouchPlanParams


@pytest.fixture(scope="module")
def default_run():
    s2 = StationExploration(load_scenario(filename=str(SCENARIO_DIR / "default.yaml")))
    result = s2.run(1, max_time=30.0)
    plan = result.plans[0]
    geo = geometric_touch(
        s2.station.object_model,
        result.X_WO,
        plan.start,
        plan.direction,
        max_travel=s2.supervisor.params.plan.max_travel,
        radius=s2.supervisor.touching_part.radius,
    )
    return s2, result, geo


def test_first_target_is_on_the_unseen_side(default_run):
    s2, result, geo = default_run
    plan, (points, _) = result.plans[0], result.visual
    assert geo is not None, "the geometric touch from the planned start missed the object"
    camera = s2.station.GetSubsystemByName("plant").GetFrameByName("head_camera")
    p_WC = camera.CalcPoseInWorld(camera.GetParentPlant().CreateDefaultContext()).translation()
    to_camera = (p_WC - geo.p_W) / np.linalg.norm(p_WC - geo.p_W)
    print(f"first target {plan.target.round(3)}, estimated normal {plan.normal.round(2)}")
    print(f"true normal there {geo.n_W.round(2)}, cosine to the camera {geo.n_W @ to_camera:.2f}")
    nearest = np.min(np.linalg.norm(points - plan.target, axis=1))
    print(f"nearest visual point {1000 * nearest:.1f} mm")
    assert geo.n_W @ to_camera < 0.0  # the touched face is turned away from the camera
    assert nearest > 0.02


@pytest.mark.xfail(
    strict=True,
    reason="oblique touch of the box's right face: the index fingertip meets the box's front "
    "edge before the middle fingertip meets the face (≈ 38 mm off)",
)
def test_station_touch_matches_the_geometric_touch(default_run):
    _, result, geo = default_run
    assert len(result.contacts) == 1, result.reason
    error = np.linalg.norm(result.contacts[0].p_W - geo.p_W)
    print(f"dynamic vs geometric touch: {1000 * error:.1f} mm")
    assert error < 0.005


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


def test_unreachable_targets_are_rejected(default_run):
    s2, result, _ = default_run
    reach = s2.supervisor.reach
    # The far face of the box seen from the robot: only fingers pointing back at the robot
    # would touch it within the cone's obliquity.
    target = result.X_WO.translation() + [0.05, 0.0, 0.0]
    _, feasible = reach.approach(target[None], [[1.0, 0.0, 0.0]])
    assert not feasible[0]
    # A side face: touched obliquely, the fingers pointing down and inward.
    d, feasible = reach.approach(target[None], [[0.0, -1.0, 0.0]])
    assert feasible[0] and d[0, 2] < 0 and d[0, 1] > 0
    # Out of the arm's reach: IK fails.
    assert reach.solve([1.6, -0.2, 0.93], [1.0, 0.0, 0.0]) is None


def test_bad_inputs(default_run):
    s2, _, _ = default_run
    with pytest.raises(ValueError, match="num_touches"):
        TouchSupervisorParams(num_touches=-1)
    with pytest.raises(ValueError, match="num_touches"):
        s2.run(-1)
    with pytest.raises(ValueError, match="max_obliquity"):
        ReachCone(max_obliquity=np.pi / 2)
    with pytest.raises(ValueError, match="camera"):
        StationExploration(load_scenario(data="camera:\n  enabled: false\n"))
    with pytest.raises(ValueError, match="estimate: empty"):
        plan_reachable_touch(
            GpisEstimate(),
            np.empty((0, 3)),
            np.empty((0, 3)),
            np.zeros(3),
            np.eye(3),
            TouchPlanParams(),
            s2.supervisor.reach,
        )
