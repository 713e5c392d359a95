"""Stage S2 on the station: the dynamic touch agrees with the geometric one; targets are on the
unseen side and reachable; bad inputs raise."""

import numpy as np
import pytest

from vhdrake.station import load_scenario
from vhdrake.station_exploration import StationExploration
from vhdrake.surface_estimate import GpisEstimate, estimate_surface
from vhdrake.systems.touch_supervisor import (
    TouchSupervisorParams,
    plan_reachable_touch,
    points_back_or_up,
)
from vhdrake.touch import geometric_touch
from vhdrake.visuo_haptic import TouchPlanParams, plan_touch

BOX = (
    "object:\n  name: box\n  params:\n    size: [0.06, 0.08, 0.12]\n  resting: true\n"
    "  xy: [0.6, -0.2]\n  yaw_deg: 48\ncamera:\n  rate_hz: 1.0\n"
)


@pytest.fixture(scope="module")
def box_run():
    s2 = StationExploration(load_scenario(data=BOX), force_threshold=1.0)
    return s2, s2.run(1, max_time=15.0)


def test_station_touch_matches_the_geometric_touch(box_run):
    s2, result = box_run
    assert len(result.contacts) == 1, result.reason
    plan, contact = result.plans[-1], result.contacts[0]
    geo = geometric_touch(
        s2.station.object_model,
        result.X_WO,
        plan.start,
        plan.direction,
        max_travel=s2.supervisor.params.plan.max_travel,
        radius=s2.supervisor.touching_part.radius,
    )
    assert geo is not None, "the geometric sphere sweep missed the target the station touched"
    error = np.linalg.norm(contact.p_W - geo.p_W)
    print(f"dynamic vs geometric touch: {1000 * error:.1f} mm")
    assert error < 0.005
    assert result.estimate.num_contacts == 1


def test_first_target_is_on_the_unseen_side(box_run):
    # Without the reach restriction: with it, the right arm's fingertip reaches only faces
    # the head camera also sees on this box (see the supervisor's points_back_or_up).
    s2, result = box_run
    points, normals = result.visual
    estimate = estimate_surface(points, normals, np.empty((0, 3)), np.empty((0, 3)), s2.gpis)
    plan = plan_touch(
        estimate,
        points,
        normals,
        points.mean(axis=0) + [0, 0, 0.3],
        np.eye(3),
        s2.supervisor.params.plan,
        support_z=s2.gpis.support_z,
    )
    plant = s2.station.GetSubsystemByName("plant")
    X_WC = plant.GetFrameByName("head_camera").CalcPoseInWorld(plant.CreateDefaultContext())
    faces_away = np.dot(plan.choice.normal, X_WC.translation() - plan.target) < 0
    unseen = np.min(np.linalg.norm(points - plan.target, axis=1)) > 0.02
    assert faces_away or unseen


def test_unreachable_targets_are_rejected(box_run):
    s2, result = box_run
    reach = s2.supervisor.reach
    # Behind the box: touching its far face would point the fingers back at the robot.
    far = np.array([[0.7, -0.2, 0.93]])
    ok = points_back_or_up(far, [[1.0, 0.0, 0.0]], reach.p_W_shoulder, reach.x_nominal)
    assert not ok[0]
    # Out of the arm's reach: IK fails.
    assert reach.solve([1.6, -0.2, 0.93], [1.0, 0.0, 0.0]) is None
    assert all(np.linalg.norm(p.target - [1.6, -0.2, 0.93]) > 0.5 for p in result.plans)


def test_bad_inputs(box_run):
    s2, _ = box_run
    with pytest.raises(ValueError, match="num_touches"):
        TouchSupervisorParams(num_touches=-1)
    with pytest.raises(ValueError, match="num_touches"):
        s2.run(-1)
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
