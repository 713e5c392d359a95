"""MeshSdf: the grid signed distance field the hand model and the labels query."""

import numpy as np
import pytest
import trimesh
from scipy.ndimage import map_coordinates

from vhdrake import objects
from vhdrake.grasping.sdf import MeshSdf


@pytest.fixture(scope="module")
def box():
    mesh = trimesh.creation.box((0.06, 0.04, 0.1))
    return mesh, MeshSdf.from_mesh(mesh)


def test_interpolation_equals_scipy_trilinear_inside_the_grid():
    rng = np.random.default_rng(0)
    values = rng.normal(size=(7, 5, 9))
    sdf = MeshSdf(trimesh.creation.box(), origin=(-0.1, 0.2, 0.0), spacing=0.01, values=values)
    hi = sdf.origin + 0.01 * (np.array(values.shape) - 1)
    p = rng.uniform(sdf.origin, hi, (500, 3))
    p[:3] = [sdf.origin, hi, sdf.origin + 0.01 * np.array([3, 2, 4])]  # corners, a node
    idx = ((p - sdf.origin) / 0.01).T
    ref = map_coordinates(values, idx, order=1, mode="nearest", prefilter=False)
    np.testing.assert_allclose(sdf(p), ref, atol=1e-12)
    assert sdf(p[2]) == pytest.approx(values[3, 2, 4], abs=1e-12)


def test_outside_the_grid_the_nearest_value_minus_the_distance_to_the_grid():
    values = np.arange(27, dtype=float).reshape(3, 3, 3)
    sdf = MeshSdf(trimesh.creation.box(), origin=(0, 0, 0), spacing=1.0, values=values)
    # 3 below x = 0 and 4 beyond z = 2 from the node (0, 1, 2): 5 from the grid box
    assert sdf(np.array([-3.0, 1.0, 6.0])) == pytest.approx(values[0, 1, 2] - 5.0)
    assert sdf(np.zeros((2, 0, 3))).shape == (2, 0)


def test_values_match_the_exact_signed_distance_near_and_far(box):
    mesh, sdf = box
    rng = np.random.default_rng(1)
    near = rng.uniform(-0.06, 0.06, (400, 3))
    exact = objects.signed_distance(mesh, near)
    assert np.max(np.abs(sdf(near) - exact)) < 0.6 * sdf.spacing
    far = rng.normal(size=(100, 3))
    far = 0.5 * far / np.linalg.norm(far, axis=1, keepdims=True)  # 0.5 m out: off the grid
    d = sdf(far)
    assert np.all(d < 0) and np.all(d <= objects.signed_distance(mesh, far) + 1e-9)


def test_a_malformed_grid_is_refused_and_non_finite_points_give_nan():
    box = trimesh.creation.box()
    with pytest.raises(ValueError, match="values"):
        MeshSdf(box, origin=(0, 0, 0), spacing=0.01, values=np.zeros((4, 1, 4)))
    with pytest.raises(ValueError, match="origin"):
        MeshSdf(box, origin=(0, 0), spacing=0.01, values=np.zeros((4, 4, 4)))
    with pytest.raises(ValueError, match="spacing"):
        MeshSdf(box, origin=(0, 0, 0), spacing=0.0, values=np.zeros((4, 4, 4)))
    sdf = MeshSdf(box, origin=(0, 0, 0), spacing=0.01, values=np.ones((4, 4, 4)))
    d = sdf(np.array([[np.nan, 0, 0], [0, np.inf, 0], [0.01, 0.01, 0.01]]))
    assert np.isnan(d[:2]).all() and d[2] == pytest.approx(1.0)
