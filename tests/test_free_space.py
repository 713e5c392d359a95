"""DepthView: what a depth camera saw to be empty."""

import numpy as np
import pytest

from vhdrake.perception.free_space import DepthView

K = np.array([[100.0, 0.0, 32.0], [0.0, 100.0, 24.0], [0.0, 0.0, 1.0]])


def wall_view(depth=1.0, X_WC=None):
    """A 64 × 48 camera facing a wall ``depth`` m ahead (camera at W's origin, z forward)."""
    return DepthView(depth=np.full((48, 64), depth), K=K, X_WC=np.eye(4) if X_WC is None else X_WC)


def test_points_in_front_of_the_measured_depth_are_free():
    view = wall_view()
    p = np.array([[0, 0, 0.5], [0, 0, 0.999], [0, 0, 1.2], [5.0, 0, 1.0], [0, 0, -0.5]])
    np.testing.assert_array_equal(
        view.seen_free(p, margin=0.005), [True, False, False, False, False]
    )


def test_unknown_pixels_give_no_evidence_and_too_far_is_free_up_to_max_range():
    depth = np.full((48, 64), np.nan)
    depth[:, 32:] = np.inf
    view = DepthView(depth=depth, K=K, X_WC=np.eye(4), max_range=2.0)
    left, right = [-0.05, 0.0, 1.0], [0.05, 0.0, 1.0]
    np.testing.assert_array_equal(
        view.seen_free([left, right, [0.1, 0.0, 2.5]]), [False, True, False]
    )


def test_pose_and_free_space_points():
    # The camera 1 m above the table looking straight down: C's z is −z_W, C's x is x_W.
    X_WC = np.eye(4)
    X_WC[:3, :3] = np.diag([1.0, -1.0, -1.0])
    X_WC[:3, 3] = [0.2, 0.0, 1.0]
    view = wall_view(depth=1.0, X_WC=X_WC)
    np.testing.assert_allclose(view.camera_position, [0.2, 0.0, 1.0])
    assert view.seen_free([[0.2, 0.0, 0.5]])[0] and not view.seen_free([[0.2, 0.0, -0.1]])[0]
    pts = view.free_space_points(stride=8, offsets=(0.01, 0.03))
    assert len(pts) == 2 * 6 * 8
    # On the pixels' rays, 1 cm or 3 cm (along the ray) in front of the table z_W = 0.
    c = view.camera_position
    hit = c + (pts - c) * (c[2] / (c[2] - pts[:, 2]))[:, None]
    along = np.linalg.norm(hit - pts, axis=1)
    np.testing.assert_allclose(np.sort(along)[[0, -1]], [0.01, 0.03], atol=1e-12)
    assert set(np.round(along, 12)) == {0.01, 0.03}
    assert np.all(view.seen_free(pts, margin=0.005))


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="depth"):
        DepthView(depth=np.zeros(5), K=K, X_WC=np.eye(4))
    with pytest.raises(ValueError, match="K"):
        DepthView(depth=np.ones((4, 4)), K=np.eye(2), X_WC=np.eye(4))
    with pytest.raises(ValueError, match="X_WC"):
        DepthView(depth=np.ones((4, 4)), K=K, X_WC=np.full((4, 4), np.nan))
    with pytest.raises(ValueError, match="margin"):
        wall_view().seen_free([[0, 0, 0.5]], margin=-1)
    with pytest.raises(ValueError, match="offsets"):
        wall_view().free_space_points(offsets=(0.0,))


def test_object_free_evidence_of_an_object_box_below_the_floor_is_empty():
    from vhdrake.perception.free_space import object_free_evidence

    view = wall_view(depth=1.0)
    points = np.array([[0.0, 0.0, 0.97], [0.01, 0.0, 0.98]])  # just in front of the wall
    fp, fd = object_free_evidence(view, points, floor_z=1.05)
    assert fp.shape == (0, 3) and fd.shape == (0,)
    fp, fd = object_free_evidence(view, points)  # no floor: the rays in front of the wall
    assert len(fp) > 0 and np.all(fd > 0)
