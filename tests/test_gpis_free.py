"""Outside evidence (free points), the support prior and the voxel method of the estimate."""

import numpy as np
import pytest

from vhdrake.perception.free_space import DepthView
from vhdrake.surface.estimate import GpisParams, estimate_surface
from vhdrake.surface.gpis import Gpis, fibonacci_sphere
from vhdrake.surface.priors import support_prior, voxel_average


def half_sphere(r=0.05):
    n = fibonacci_sphere(200)
    n = n[n[:, 0] < 0.3]  # the camera saw the −x side
    return r * n, n


@pytest.mark.parametrize("kernel", ["thin_plate", "squared_exponential"])
def test_free_points_pull_the_mean_outside(kernel):
    p, n = half_sphere()
    free = np.array([[0.07, 0.0, 0.0], [0.07, 0.02, 0.0]])
    params = GpisParams(kernel=kernel)
    before = estimate_surface(p, n, [], [], params).mean(free)
    est = estimate_surface(p, n, [], [], params, free_points=free, free_distances=[0.02, 0.02])
    after = est.mean(free)
    assert np.all(after < before) and np.all(np.abs(after + 0.02) < 0.005)
    # The free points stay in the model when contacts are appended (incrementally or refit).
    grown = est.with_contacts([[0.05, 0.0, 0.0]], [[1.0, 0.0, 0.0]])
    assert len(grown.gpis.free_points) == 2 and np.all(grown.mean(free) < 0)
    if kernel == "thin_plate":
        assert np.isfinite(est.variance(free)).all()  # the SE twin has them too


def test_masked_system_equals_value_only_observations():
    """With normals, a free point adds one value row: same as an SE model fitted by hand."""
    p, n = half_sphere()
    free = np.array([[0.08, 0.0, 0.0]])
    g = Gpis(kernel="squared_exponential").fit(p, n, free_points=free, free_values=[-0.03])
    assert g.weights.shape == (len(p) + 1, 4)
    assert np.all(g.weights[-1, 1:] == 0.0)  # no gradient observation at the free point
    assert abs(g.mean(free)[0] + 0.03) < 0.01


def test_bad_free_input_is_named():
    p, n = half_sphere()
    with pytest.raises(ValueError, match="free_distances"):
        estimate_surface(p, n, [], [], GpisParams(), free_points=np.zeros((2, 3)))
    with pytest.raises(ValueError, match="free_points"):
        estimate_surface(p, n, [], [], GpisParams(), free_points=np.zeros((2, 2)), free_distances=1)
    with pytest.raises(ValueError, match="free_distances"):
        estimate_surface(
            p, n, [], [], GpisParams(), free_points=np.zeros((2, 3)), free_distances=[-1, 0]
        )
    with pytest.raises(ValueError, match="method"):
        GpisParams(method="magic")


def test_support_prior_points():
    vp = np.array([[0, 0, 0.1], [0.1, 0, 0.1], [0.1, 0.1, 0.1], [0, 0.1, 0.1]], dtype=float)
    off = support_prior(vp, np.empty((0, 3)), GpisParams(support_z=0.0))
    assert all(len(a) == 0 for a in off)
    sp, sn, fp, fd = support_prior(
        vp, np.empty((0, 3)), GpisParams(support_z=0.0, support_contacts=True, support_free=True)
    )
    assert len(sp) > 50 and np.all(sp[:, 2] == 0.0) and np.all(sn == [0, 0, -1])
    assert np.all((sp[:, :2] > 0) & (sp[:, :2] < 0.1))  # inside the seen footprint
    assert np.all(fp[:, 2] < 0) and np.allclose(-fp[:, 2], fd)


def test_voxel_method_caps_the_visual_points():
    rng = np.random.default_rng(0)
    n = fibonacci_sphere(3000)
    p = 0.05 * n + rng.normal(0, 1e-4, n.shape)
    vp, vn = voxel_average(p, n, 300)
    assert 100 < len(vp) <= 300 and np.allclose(np.linalg.norm(vn, axis=1), 1.0)
    est = estimate_surface(p, n, [], [], GpisParams(method="voxel", max_visual=300))
    assert est.num_visual == len(vp) and est.mesh is not None


def test_free_evidence_lies_in_front_of_the_wall_inside_the_box():
    K = np.array([[100.0, 0.0, 31.5], [0.0, 100.0, 23.5], [0.0, 0.0, 1.0]])
    view = DepthView(depth=np.full((48, 64), 1.0), K=K, X_WC=np.eye(4))
    p, d = view.free_evidence([-0.1, -0.1, 0.9], [0.1, 0.1, 1.0], voxel=0.02)
    assert len(p) > 10 and np.all(p[:, 2] < 1.0) and np.all(view.seen_free(p, 0.005))
    assert np.all((d > 0) & (d <= 0.04 + 1e-12))
    _, d_near = view.free_evidence(
        [-0.1, -0.1, 0.9], [0.1, 0.1, 1.0], voxel=0.02, near_points=[[0.0, 0.0, 0.99]]
    )
    assert np.all(d_near <= d + 1e-12) and d_near.min() < 0.02
    with pytest.raises(ValueError, match="lower/upper"):
        view.free_evidence([0, 0, 0], [0, 0, 0])


def test_symmetry_completion_mirrors_the_front_to_the_back():
    """A box seen from −x: top and front face; the mirror plane through the top's middle
    puts the front face at the back."""
    from vhdrake.surface.priors import symmetry_completion

    g = np.linspace(-0.03, 0.03, 13)
    gy, gz = np.meshgrid(g, np.linspace(0.0, 0.05, 11))
    front = np.column_stack([np.full(gy.size, -0.03), gy.ravel(), gz.ravel()])
    gx, gy2 = np.meshgrid(g, g)
    top = np.column_stack([gx.ravel(), gy2.ravel(), np.full(gx.size, 0.05)])
    p = np.vstack([front, top])
    n = np.vstack([np.tile([-1.0, 0, 0], (len(front), 1)), np.tile([0, 0, 1.0], (len(top), 1))])
    # The camera at −x saw the space in front of the front face empty.
    sp, sn, plane = symmetry_completion(
        p, n, lambda q: q[:, 0] < -0.032, angles_deg=(0,), viewpoint=[-1.0, 0.0, 0.5]
    )
    assert plane is not None and abs(abs(plane[0][0]) - 1.0) < 1e-9
    assert abs(plane[1] * np.sign(plane[0][0])) < 0.003  # through x = 0
    assert len(sp) > 0.8 * len(front) and np.allclose(sp[:, 0], 0.03, atol=0.006)
    assert np.allclose(sn, [1.0, 0.0, 0.0])
    # Free space where the back would be: that plane is rejected.
    sp2, _, plane2 = symmetry_completion(
        p, n, lambda q: (q[:, 0] > 0.02) | (q[:, 0] < -0.032), angles_deg=(0,)
    )
    assert plane2 is None or not np.any(sp2[:, 0] > 0.02)
