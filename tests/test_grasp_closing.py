"""first_stops: where a closing digit first reaches the object or the table."""

import numpy as np
import trimesh

from vhdrake.grasping.closing import first_stops
from vhdrake.grasping.sdf import MeshSdf
from vhdrake.grasping.support import SupportPlane

RADIUS = 0.005


def _sweep(K=10):
    """Two segments (3 samples each) in P moving down in z by 1 cm per step from z = 8 cm;
    segment 1 lies 2 cm lower than segment 0."""
    pts = np.zeros((1, K, 2, 3, 3))
    pts[..., 0] = np.linspace(-0.01, 0.01, 3)
    for k in range(K):
        pts[0, k, 0, :, 2] = 0.08 - 0.01 * k
        pts[0, k, 1, :, 2] = 0.06 - 0.01 * k
    pts[0, :, 1, 1, 2] -= 0.002  # the middle sample of segment 1 lies deepest
    return pts


def test_the_first_step_that_reaches_the_object_and_its_deepest_sample():
    sdf = MeshSdf.from_mesh(trimesh.creation.box((0.2, 0.2, 0.04)))  # top at z = 2 cm
    pts = _sweep()
    R, o = np.eye(3)[None], np.zeros((1, 3))
    step, stopped, on_obj, deepest = first_stops(pts, R, o, [0], [[True, True]], RADIUS, sdf)
    # segment 1 (z = 6 − k cm, its middle 2 mm lower) reaches z ≤ 2.5 cm first, at k = 4
    assert step[0] == 4
    assert stopped[0].tolist() == [False, True] and on_obj[0].tolist() == [False, True]
    np.testing.assert_allclose(deepest[0, 1], [0.0, 0.0, 0.018], atol=1e-12)
    np.testing.assert_array_equal(deepest[0, 0], 0.0)
    # A resting segment 1 and a later first step: segment 0 stops at k = 6.
    step, stopped, _, _ = first_stops(pts, R, o, [5], [[True, False]], RADIUS, sdf)
    assert step[0] == 6 and stopped[0].tolist() == [True, False]


def test_the_table_stops_a_segment_without_contact_and_poses_apply():
    far = MeshSdf.from_mesh(trimesh.creation.box((0.02, 0.02, 0.02)).apply_translation([1, 0, 0]))
    table = SupportPlane.table(0.03)
    pts = _sweep()
    step, stopped, on_obj, _ = first_stops(
        pts, np.eye(3)[None], np.zeros((1, 3)), [0], [[True, True]], RADIUS, far, table
    )
    assert step[0] == 3 and stopped[0].tolist() == [False, True] and not on_obj.any()
    # Two hands with the sweep turned upside down about x and lifted 20 cm, no table: the
    # samples rise, away from everything, and nothing stops them.
    R = np.diag([1.0, -1.0, -1.0])[None].repeat(2, axis=0)
    o = np.array([[0, 0, 0.2], [0, 0, 0.2]])
    step, stopped, on_obj, _ = first_stops(pts, R, o, [0, 0], np.ones((2, 2), bool), RADIUS, far)
    assert step.tolist() == [-1, -1] and not stopped.any()
