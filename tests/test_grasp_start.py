"""Where the arm starts a grasp trajectory (``control.grasp_start``): the first wrist-pitch
scale whose pre-grasp, start and grasp poses the IK reaches, with a stand-in IK."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from vhdrake.control.grasp_start import reachable_grasp_start
from vhdrake.control.grasp_trajectory import COORDINATED_KEY_POINTS, grasp_trajectory_at
from vhdrake.control.reach import backed_off

TOP = RigidTransform(RotationMatrix.MakeXRotation(np.pi), [0.55, -0.25, 0.95])  # z_G down
SIDE = RigidTransform(RotationMatrix.MakeYRotation(np.pi / 2), [0.55, -0.25, 0.95])


class TiltLimitedReach:
    """Stand-in IK: reaches every pose within ``max_deg`` of the grasp's orientation; logs the
    poses asked for."""

    def __init__(self, X_grasp: RigidTransform, max_deg: float):
        self.R, self.max_deg, self.asked = X_grasp.rotation(), max_deg, []

    def solve_tcp(self, X, q_seed=None):
        self.asked.append(X)
        angle = self.R.inverse().multiply(X.rotation()).ToAngleAxis().angle()
        return np.full(8, 0.1) if np.degrees(angle) <= self.max_deg + 1e-9 else None


@pytest.mark.parametrize(("max_deg", "scale"), [(30, 1.0), (20, 0.5), (5, 0.0)])
def test_first_reachable_pitch_scale_is_taken(max_deg, scale):
    reach = TiltLimitedReach(TOP, max_deg)
    start = reachable_grasp_start(
        reach, COORDINATED_KEY_POINTS, TOP, np.zeros(8), 0.09, (1.0, 0.5, 0.0)
    )
    assert start is not None and start.pitch_scale == scale
    kp = COORDINATED_KEY_POINTS.with_pitch_scale(scale)
    X_start = grasp_trajectory_at(kp, TOP, 0.0).X_WD
    assert start.X_start.IsExactlyEqualTo(X_start)
    assert start.X_pre.IsNearlyEqualTo(backed_off(X_start, 0.09), 1e-12)
    assert np.array_equal(start.q_pre, np.full(8, 0.1))
    assert reach.asked[-1].IsExactlyEqualTo(TOP)  # the grasp pose is checked last


def test_full_pitch_only_gives_up_where_it_is_out_of_reach():
    reach = TiltLimitedReach(TOP, 20)
    assert reachable_grasp_start(reach, COORDINATED_KEY_POINTS, TOP, np.zeros(8), 0.09) is None
    assert len(reach.asked) == 1  # the pre-grasp failed: nothing else was tried


def test_a_grasp_that_does_not_pitch_is_tried_once():
    """A side grasp starts unpitched at every scale: one start pose, IK asked once."""
    reach = TiltLimitedReach(SIDE, -1.0)  # reaches nothing
    start = reachable_grasp_start(
        reach, COORDINATED_KEY_POINTS, SIDE, np.zeros(8), 0.09, (1.0, 0.5, 0.0)
    )
    assert start is None and len(reach.asked) == 1
