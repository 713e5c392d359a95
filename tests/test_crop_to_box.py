"""S1's workspace crop: a closed box, order kept, non-finite rows dropped."""

import numpy as np

from vhdrake.perception.object_cloud import crop_to_box

LOWER = np.array([0.7, -0.3, 0.7])
UPPER = np.array([1.1, 0.1, 1.1])


def test_crop_keeps_points_on_the_faces_and_the_order():
    rng = np.random.default_rng(0)
    points = rng.uniform(LOWER - 0.05, UPPER + 0.05, (500, 3))
    points[:3] = [LOWER, UPPER, [0.9, 0.1, 0.9]]  # on corners / a face: inside (closed box)
    cropped = crop_to_box(points, LOWER, UPPER)
    inside = np.all((points >= LOWER) & (points <= UPPER), axis=1)
    np.testing.assert_array_equal(cropped, points[inside])
    np.testing.assert_array_equal(cropped[:3], points[:3])
    assert 0 < len(cropped) < len(points)


def test_crop_drops_nan_and_inf_rows_and_accepts_empty_input():
    points = np.array([[np.nan, 0.0, 0.9], [0.9, np.inf, 0.9], [0.9, 0.0, 0.9]])
    np.testing.assert_array_equal(crop_to_box(points, LOWER, UPPER), points[2:])
    assert crop_to_box(np.empty((0, 3)), LOWER, UPPER).shape == (0, 3)
