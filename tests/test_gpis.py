"""GPIS with surface normals (vhdrake.surface): kernels, posterior, meshing, robustness."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from vhdrake.surface import MIN_EXTENT, Gpis, RadialKernel, fibonacci_sphere

KERNELS = [
    RadialKernel(name="squared_exponential", scale=0.07),
    RadialKernel(name="thin_plate", scale=0.3),
]


def sphere_contacts(n, radius=0.05, centre=(0.0, 0.0, 0.0)):
    normals = fibonacci_sphere(n)
    return np.asarray(centre) + radius * normals, normals


@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
def test_kernel_derivative_blocks_match_finite_differences(kernel):
    rng = np.random.default_rng(1)
    xa, xb = rng.uniform(-0.1, 0.1, (2, 3))
    h = 1e-6

    def block(a, b):
        return kernel.joint_covariance(a[None], b[None], with_grad=True)

    def k(a, b):
        return kernel.joint_covariance(a[None], b[None], with_grad=False)[0, 0]

    K = block(xa, xb)
    eye = np.eye(3)
    dk_da = np.array([(k(xa + h * e, xb) - k(xa - h * e, xb)) / (2 * h) for e in eye])
    dk_db = np.array([(k(xa, xb + h * e) - k(xa, xb - h * e)) / (2 * h) for e in eye])
    np.testing.assert_allclose(K[1:, 0], dk_da, rtol=1e-6, atol=1e-9)  # cov(∂f(a), f(b))
    np.testing.assert_allclose(K[0, 1:], dk_db, rtol=1e-6, atol=1e-9)  # cov(f(a), ∂f(b))
    # Mixed second derivatives: finite differences of the analytic first derivative in b.
    d2 = np.array(
        [(block(xa, xb + h * e)[1:, 0] - block(xa, xb - h * e)[1:, 0]) / (2 * h) for e in eye]
    ).T
    np.testing.assert_allclose(K[1:, 1:], d2, rtol=1e-5, atol=1e-7)
    # Symmetry of the joint covariance (eq 3.39/3.40).
    np.testing.assert_allclose(block(xb, xa), K.T, rtol=1e-12, atol=1e-15)


def test_thin_plate_gradient_block_is_indefinite():
    """The fact the design rests on: thin plate + normals is not positive definite."""
    x, _ = sphere_contacts(60)
    R = np.max(np.linalg.norm(x[:, None] - x[None], axis=-1))
    K = RadialKernel(name="thin_plate", scale=R).joint_covariance(x, x, with_grad=True)
    eig = np.linalg.eigvalsh(K)
    assert eig.min() < -0.01 * eig.max()


@pytest.mark.parametrize("kernel", ["thin_plate", "squared_exponential"])
def test_fast_queries_match_explicit_covariance_vectors(kernel):
    p, n = sphere_contacts(40)
    rng = np.random.default_rng(2)
    q = rng.uniform(-0.09, 0.09, (300, 3))
    for use_normals in (True, False):
        g = Gpis(kernel=kernel, use_normals=use_normals).fit(p, n)
        kstar = g.kernel.value_covariance(g.observation_points, q, use_normals)
        f_ref = kstar.T @ g.weights.ravel()
        f, grad = g.mean_and_gradient(q)
        np.testing.assert_allclose(f, f_ref, rtol=1e-9, atol=1e-12 * np.abs(f_ref).max())
        eps = 1e-6
        num = np.column_stack(
            [(g.mean(q + eps * e) - g.mean(q - eps * e)) / (2 * eps) for e in np.eye(3)]
        )
        np.testing.assert_allclose(grad, num, rtol=1e-5, atol=1e-6 * np.abs(num).max())
        np.testing.assert_allclose(g.gradient(q), grad)
        np.testing.assert_allclose(g.mean(q), f)


@pytest.mark.parametrize("kernel", ["thin_plate", "squared_exponential"])
def test_interpolates_zero_values_and_normals(kernel):
    rng = np.random.default_rng(3)
    p, n = sphere_contacts(25)
    n = n + 0.2 * rng.normal(size=n.shape)  # normals need not be radial to be interpolated
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    g = Gpis(kernel=kernel, noise_value=1e-6, noise_normal=1e-6).fit(p, n)
    f, grad = g.mean_and_gradient(p)
    assert np.max(np.abs(f)) < 1e-5
    # Sign convention of eq 3.5: ∇f points inwards, i.e. equals minus the outward normal.
    np.testing.assert_allclose(grad, -n, atol=1e-3)
    np.testing.assert_allclose(g.surface_normals(p), n, atol=1e-3)


def test_sign_convention_inside_positive_outside_negative():
    p, n = sphere_contacts(50)
    for kernel in ("thin_plate", "squared_exponential"):
        for use_normals in (True, False):
            g = Gpis(kernel=kernel, use_normals=use_normals).fit(p, n)
            assert g.mean([[0.0, 0.0, 0.0]])[0] > 0, (kernel, use_normals)
            assert g.mean([[0.08, 0.0, 0.0]])[0] < 0, (kernel, use_normals)


def test_variance_vanishes_at_data_and_reverts_to_prior_far_away():
    p, n = sphere_contacts(30)
    for use_normals in (True, False):
        g = Gpis(
            kernel="squared_exponential",
            length_scale=0.05,
            noise_value=1e-5,
            noise_normal=1e-5,
            use_normals=use_normals,
        ).fit(p, n)
        assert np.max(g.variance(p[:10])) < 1e-6
        far = g.variance([[1.0, 1.0, 1.0]])
        np.testing.assert_allclose(far, 1.0, atol=1e-9)  # k(x, x) = 1
        mid = g.variance([[0.0, 0.0, 0.12]])[0]
        assert 0.0 < mid < 1.0
    with pytest.raises(ValueError, match="thin-plate"):
        Gpis(kernel="thin_plate").fit(p, n).variance(p)


def test_normals_reduce_variance_near_contacts():
    """Derivative observations carry information: variance near a contact drops with them."""
    p, n = sphere_contacts(12)
    q = p * 1.15
    with_n = Gpis(kernel="squared_exponential", use_normals=True).fit(p, n).variance(q)
    without = Gpis(kernel="squared_exponential", use_normals=False)
    without.fit(p)
    v_without = without.variance(q)
    assert np.mean(with_n) < np.mean(v_without)


def test_sphere_from_50_contacts_meshes_within_1mm():
    radius = 0.05
    p, n = sphere_contacts(50, radius=radius, centre=(0.3, -0.1, 0.8))
    g = Gpis().fit(p, n)
    mesh = g.mesh(np.array([p.min(0) - 0.02, p.max(0) + 0.02]), resolution=48)
    d = np.linalg.norm(mesh.vertices - (0.3, -0.1, 0.8), axis=1) - radius
    rmse = float(np.sqrt(np.mean(d**2)))
    assert rmse < 1e-3, rmse
    assert mesh.is_watertight
    assert mesh.volume > 0  # faces wind outwards
    radial = (mesh.vertices - (0.3, -0.1, 0.8)) / radius
    assert np.min(np.sum(mesh.vertex_normals * radial, axis=1)) > 0.9


def _plane_height(g, xs, z_range=(-0.02, 0.02)):
    """Height of the zero crossing of f along z at each x (y = 0), by bisection."""
    heights = []
    for x in xs:
        lo, hi = z_range
        f_lo = g.mean([[x, 0.0, lo]])[0]
        if np.sign(f_lo) == np.sign(g.mean([[x, 0.0, hi]])[0]):
            heights.append(np.nan)
            continue
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            f_mid = g.mean([[x, 0.0, mid]])[0]
            if np.sign(f_mid) == np.sign(f_lo):
                lo, f_lo = mid, f_mid
            else:
                hi = mid
        heights.append(0.5 * (lo + hi))
    return np.array(heights)


def test_fig_3_11_flat_surface():
    """Three contacts on a plane: without normals an oval, with normals the plane itself.

    Heights are read within 2 cm of the plane: the thin-plate R is the data extent (6 cm), and
    further out than R from every contact the kernel rises again (far-field, not modelled).
    """
    x = np.array([-0.03, 0.0, 0.03])
    p = np.column_stack([x, np.zeros(3), np.zeros(3)])
    n = np.tile([0.0, 0.0, 1.0], (3, 1))
    with_n = Gpis().fit(p, n)
    without = Gpis(use_normals=False).fit(p, inside_point=[0.0, 0.0, -0.03])
    xs = np.linspace(-0.04, 0.04, 9)
    err_with = np.nanmax(np.abs(_plane_height(with_n, xs)))
    h_without = _plane_height(without, xs)
    err_without = np.nanmax(np.abs(h_without))
    # Measured: with normals ≈ 0.5 µm off the plane; without, the oval departs by millimetres.
    assert err_with < 1e-4
    assert err_without > 10 * err_with


def test_fig_3_11_corner():
    """Three contacts on a top face and one on the side: normals extrapolate the edge."""
    p = np.array([[-0.04, 0, 0.0], [-0.02, 0, 0.0], [0.0, 0, 0.0], [0.03, 0, -0.03]])
    n = np.array([[0, 0, 1.0], [0, 0, 1.0], [0, 0, 1.0], [1.0, 0, 0]])
    with_n = Gpis().fit(p, n)
    without = Gpis(use_normals=False).fit(p, inside_point=[-0.01, 0.0, -0.04])
    corner = np.array([[0.03, 0.0, 0.0]])  # true corner of the object
    # Where along the diagonal towards the corner does the estimate end?
    ts = np.linspace(0.0, 1.2, 121)
    start = np.array([0.0, 0.0, -0.03])
    ray = start + ts[:, None] * (corner - start)

    def extent(g):
        inside = g.mean(ray) > 0
        return ts[np.argmin(inside)] if not inside.all() else ts[-1]

    # Without normals the estimate cuts the corner (underestimates the object: measured
    # t ≈ 0.45); with normals it extrapolates both faces up to and past the corner (t ≥ 1).
    assert extent(with_n) >= 1.0
    assert extent(without) < 0.7


def test_fig_3_11_stairs():
    """Two steps: with normals the local orientation at every contact is reproduced."""
    p = np.array(
        [
            [-0.05, 0, 0.0],
            [-0.03, 0, 0.0],
            [-0.01, 0, -0.01],  # riser of the first step
            [0.01, 0, -0.02],
            [0.03, 0, -0.03],  # riser of the second step
            [0.05, 0, -0.04],
        ]
    )
    n = np.array([[0, 0, 1.0], [0, 0, 1.0], [1.0, 0, 0], [0, 0, 1.0], [1.0, 0, 0], [0, 0, 1.0]])
    # Noise-free ground truth: small observation noise, so the normals are interpolated.
    with_n = Gpis(noise_value=1e-5, noise_normal=1e-4).fit(p, n)
    without = Gpis(use_normals=False, noise_value=1e-5).fit(p, inside_point=[-0.03, 0.0, -0.06])

    def angle_error(g):
        est = g.surface_normals(p)
        return np.degrees(np.arccos(np.clip(np.sum(est * n, axis=1), -1, 1)))

    err_with, err_without = angle_error(with_n), angle_error(without)
    assert err_with.max() < 5.0
    assert err_without.mean() > 20.0


def test_incremental_add_equals_full_fit():
    p, n = sphere_contacts(60)
    for kernel in ("thin_plate", "squared_exponential"):
        base = Gpis(kernel=kernel).fit(p[:40], n[:40])
        grown = base.copy().add(p[40:55], n[40:55]).add(p[55:], n[55:])
        full = Gpis(kernel=kernel).fit(p, n)
        q = np.random.default_rng(0).uniform(-0.08, 0.08, (200, 3))
        np.testing.assert_allclose(grown.mean(q), full.mean(q), atol=1e-12)
        np.testing.assert_allclose(grown.gradient(q), full.gradient(q), atol=1e-9)
        if kernel == "squared_exponential":
            np.testing.assert_allclose(grown.variance(q), full.variance(q), atol=1e-10)
        assert base.num_observations == 40  # the copy grew, the original did not
        assert grown.num_observations == 60


def test_copies_can_grow_independently():
    p, n = sphere_contacts(40)
    base = Gpis(kernel="squared_exponential").fit(p[:30], n[:30])
    a = base.copy().add(p[30:35], n[30:35])
    b = base.copy().add(p[35:], n[35:])
    q = np.random.default_rng(5).uniform(-0.08, 0.08, (50, 3))
    ref_a = Gpis(kernel="squared_exponential").fit(p[:35], n[:35])
    ref_b = Gpis(kernel="squared_exponential").fit(
        np.vstack([p[:30], p[35:]]), np.vstack([n[:30], n[35:]])
    )
    np.testing.assert_allclose(a.mean(q), ref_a.mean(q), atol=1e-12)
    np.testing.assert_allclose(b.mean(q), ref_b.mean(q), atol=1e-12)


def test_thin_plate_add_beyond_radius_refits_with_new_extent():
    p, n = sphere_contacts(30)
    g = Gpis(kernel="thin_plate").fit(p, n)
    R0 = g.kernel.scale
    far_p, far_n = np.array([[0.0, 0.0, 0.2]]), np.array([[0.0, 0.0, 1.0]])
    g.add(far_p, far_n)
    assert g.kernel.scale > R0
    full = Gpis(kernel="thin_plate").fit(np.vstack([p, far_p]), np.vstack([n, far_n]))
    q = np.random.default_rng(0).uniform(-0.08, 0.08, (50, 3))
    np.testing.assert_allclose(g.mean(q), full.mean(q), atol=1e-12)


def test_without_normals_add_keeps_anchors_and_interpolates():
    p, n = sphere_contacts(40)
    g = Gpis(use_normals=False, noise_value=1e-6).fit(p[:30])
    anchors = g.observation_points[30:]
    g.add(p[30:])
    assert g.num_observations == 40
    assert np.max(np.abs(g.mean(p))) < 1e-4
    np.testing.assert_array_equal(g.observation_points[30:51], anchors)


@pytest.mark.parametrize("kernel", ["thin_plate", "squared_exponential"])
def test_duplicate_and_contradictory_observations_give_bounded_weights(kernel):
    """Table 3.3: weights explode as contradictory observations approach; noise bounds them."""
    p, n = sphere_contacts(20)
    norms = []
    for gap in [1e-2, 1e-4, 1e-6, 0.0]:
        q = np.vstack([p, p[0] + gap])
        m = np.vstack([n, -n[0]])  # the same spot touched with the opposite normal
        g = Gpis(kernel=kernel).fit(q, m)
        assert np.all(np.isfinite(g.weights))
        assert np.all(np.isfinite(g.mean_and_gradient(q)[1]))
        norms.append(np.abs(g.weights).max())
    assert max(norms) < 1e6
    # Exact duplicates with zero noise: the jitter fallback keeps the system solvable.
    g = Gpis(kernel=kernel, noise_value=0.0, noise_normal=0.0).fit(
        np.vstack([p, p]), np.vstack([n, n])
    )
    assert g.jitter > 0
    assert np.all(np.isfinite(g.mean(p)))


def test_bad_inputs_raise_clear_errors():
    p, n = sphere_contacts(10)
    with pytest.raises(ValueError, match="points"):
        Gpis().fit(np.empty((0, 3)), np.empty((0, 3)))
    with pytest.raises(ValueError, match="points.*NaN"):
        Gpis().fit(np.vstack([p, [np.nan, 0, 0]]), np.vstack([n, [1, 0, 0]]))
    with pytest.raises(ValueError, match="normals"):
        Gpis().fit(p, n[:-1])
    with pytest.raises(ValueError, match="normals"):
        Gpis().fit(p, None)
    with pytest.raises(ValueError, match="normals.*zero-length"):
        Gpis().fit(p, np.zeros_like(n))
    with pytest.raises(ValueError, match="points.*shape"):
        Gpis().fit(p[:, :2], n)
    with pytest.raises(ValueError, match="kernel"):
        Gpis(kernel="matern")
    with pytest.raises(ValueError, match="noise_value"):
        Gpis(noise_value=-1.0)
    with pytest.raises(ValueError, match="length_scale"):
        Gpis(length_scale=0.0)
    with pytest.raises(ValueError, match="extent"):
        Gpis(kernel="thin_plate").fit(np.zeros((3, 3)), np.tile([0, 0, 1.0], (3, 1)))
    with pytest.raises(RuntimeError, match="fit"):
        Gpis().mean(p)
    g = Gpis().fit(p, n)
    with pytest.raises(ValueError, match="x.*NaN"):
        g.mean([[np.nan, 0, 0]])
    with pytest.raises(ValueError, match="bounds"):
        g.mesh([[0, 0, 0], [-1, 1, 1]])
    with pytest.raises(ValueError, match="resolution"):
        g.mesh([[-0.1] * 3, [0.1] * 3], resolution=2)
    with pytest.raises(ValueError, match="does not pass"):
        g.mesh([[1.0] * 3, [1.1] * 3], resolution=5)
    with pytest.raises(ValueError, match="inside_point"):
        Gpis(use_normals=False).fit(p, inside_point=[0.0, np.nan, 0.0])
    assert Gpis().fit(p, n).mean(np.empty((0, 3))).shape == (0,)


finite = st.floats(-0.2, 0.2, allow_nan=False, width=64)


@settings(max_examples=40, deadline=None)
@given(
    points=arrays(np.float64, st.tuples(st.integers(1, 25), st.just(3)), elements=finite),
    normals_seed=st.integers(0, 2**31 - 1),
    kernel=st.sampled_from(["thin_plate", "squared_exponential"]),
    use_normals=st.booleans(),
    duplicate=st.booleans(),
)
def test_random_point_sets_never_produce_nan(points, normals_seed, kernel, use_normals, duplicate):
    if duplicate:
        points = np.vstack([points, points[:1]])
    normals = np.random.default_rng(normals_seed).normal(size=points.shape)
    normals[np.linalg.norm(normals, axis=1) < 1e-6] = [0.0, 0.0, 1.0]
    g = Gpis(kernel=kernel, use_normals=use_normals)
    extent = np.ptp(points, axis=0).max() if len(points) > 1 else 0.0
    if kernel == "thin_plate" and use_normals and extent < MIN_EXTENT:
        with pytest.raises(ValueError, match="extent"):
            g.fit(points, normals)
        return
    g.fit(points, normals)
    q = np.random.default_rng(0).uniform(-0.3, 0.3, (64, 3))
    f, grad = g.mean_and_gradient(np.vstack([q, points]))
    assert np.all(np.isfinite(f)) and np.all(np.isfinite(grad))
    if kernel == "squared_exponential":
        v = g.variance(q)
        assert np.all(np.isfinite(v)) and np.all(v >= 0)


def test_support_plane_cuts_and_caps_the_estimate():
    p, n = sphere_contacts(40, radius=0.05)
    g = Gpis().fit(p, n)
    plane = ([0.0, 0.0, 1.0], -0.02)  # the object is known to lie above z = -2 cm
    mesh = g.mesh([[-0.08] * 3, [0.08] * 3], 40, support=plane)
    assert mesh.vertices[:, 2].min() > -0.02 - 1e-3
    assert mesh.is_watertight and mesh.volume > 0
    cap = mesh.vertices[:, 2] < -0.02 + 1e-3
    assert cap.sum() > 10
    np.testing.assert_allclose(
        mesh.vertex_normals[cap], np.tile([0, 0, -1.0], (cap.sum(), 1)), atol=1e-6
    )
    full = g.mesh([[-0.08] * 3, [0.08] * 3], 40)
    assert mesh.volume < full.volume
    with pytest.raises(ValueError, match="support"):
        g.mesh([[-0.08] * 3, [0.08] * 3], 20, support=([0, 0, 0], 0.0))
    with pytest.raises(ValueError, match="support"):
        g.mesh([[-0.08] * 3, [0.08] * 3], 20, support="table")
