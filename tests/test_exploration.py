"""Pure next-best-touch algorithms (vhdrake.exploration): Ψ1–Ψ4, Bézier, follower, termination."""

import numpy as np
import pytest

from vhdrake import exploration as ex
from vhdrake.core.rotations import rotation_from_vector
from vhdrake.surface import Gpis

UP = np.array([0.0, 0.0, 1.0])


def test_psi1_psi2_peak_near_mu3_and_zero_at_contact():
    params = ex.IgefParams()
    xs = np.linspace(0.0, 0.08, 801)
    s_p = np.stack([xs, 0 * xs, 0 * xs], axis=1)
    s_n = np.tile(UP, (len(xs), 1))
    psi1, psi2, psi3, psi4 = ex.igef_terms(
        s_p, s_n, np.zeros((1, 3)), np.array([0, 0, 0.01]), -UP, np.eye(3), params
    )
    prod = psi1 * psi2
    assert prod[0] == pytest.approx(0.0, abs=1e-12)  # Fig 3.17: zero at the contact
    peak = xs[np.argmax(prod)]
    assert abs(peak - params.mu3) < 0.5 * params.sigma3  # maximum near μ3
    assert np.all(psi4 == pytest.approx(1.0))  # aligned fingertip: no rotation cost
    assert np.all(np.diff(psi3) < 0)  # farther candidates cost more travel
    # Fig 3.17 with σ = μ = 1: peak of the product lies between μ and 2μ.
    unit = ex.IgefParams(sigma1=1.0, sigma3=1.0, mu3=1.0)
    xs = np.linspace(0, 4, 4001)
    p1, p2, *_ = ex.igef_terms(
        np.stack([xs, 0 * xs, 0 * xs], 1),
        np.tile(UP, (len(xs), 1)),
        np.zeros((1, 3)),
        np.array([0, 0, 1.0]),
        -UP,
        np.eye(3),
        unit,
    )
    assert 1.0 <= xs[np.argmax(p1 * p2)] <= 2.0


def test_psi4_angular_kernel():
    params = ex.IgefParams(sigma_alpha=0.7)
    angles = np.radians([0, 30, 90, 180])
    s_n = np.stack([np.sin(angles), 0 * angles, np.cos(angles)], 1)
    *_, psi4 = ex.igef_terms(
        np.zeros((4, 3)) + [0.1, 0, 0],
        s_n,
        np.zeros((1, 3)),
        np.zeros(3) + [0, 0, 0.01],
        -UP,
        np.eye(3),
        params,
    )
    expected = np.exp(-2 * np.sin(angles / 2) ** 2 / 0.7**2)
    np.testing.assert_allclose(psi4, expected, rtol=1e-12)
    assert np.all(np.diff(psi4) < 0)


@pytest.mark.parametrize("seed", range(5))
def test_bezier_meets_requirements(seed):
    rng = np.random.default_rng(seed)
    r, t_p = rng.normal(size=3) * 0.05, rng.normal(size=3) * 0.05
    v_n, t_n = rng.normal(size=3), rng.normal(size=3)
    v_n, t_n = v_n / np.linalg.norm(v_n), t_n / np.linalg.norm(t_n)
    R0 = rotation_from_vector(rng.normal(size=3))
    traj = ex.approach_trajectory(r, R0, v_n, t_p, t_n)
    k = np.linalg.norm(r - t_p)
    np.testing.assert_allclose(traj.position(0.0)[0], r, atol=1e-12)  # REQ 1
    np.testing.assert_allclose(traj.position(1.0)[0], t_p, atol=1e-12)  # REQ 2
    np.testing.assert_allclose(traj.velocity(0.0)[0], -k * v_n, atol=1e-12)  # REQ 3
    np.testing.assert_allclose(traj.velocity(1.0)[0], -k * t_n, atol=1e-12)  # REQ 4
    # REQ 5: derivative matches finite differences everywhere in [0, 1].
    taus = np.linspace(0.01, 0.99, 50)
    h = 1e-6
    fd = (traj.position(taus + h) - traj.position(taus - h)) / (2 * h)
    np.testing.assert_allclose(traj.velocity(taus), fd, atol=1e-6)
    # Orientation: starts at R0, ends with z along the target normal.
    np.testing.assert_allclose(traj.orientation(0.0), R0, atol=1e-12)
    np.testing.assert_allclose(traj.orientation(1.0)[:, 2], t_n, atol=1e-9)
    # Arc length: quadrature against a dense polyline.
    dense = traj.position(np.linspace(0, 1, 20001))
    assert traj.length == pytest.approx(
        np.sum(np.linalg.norm(np.diff(dense, axis=0), axis=1)), rel=1e-3
    )
    # Extension beyond τ = 1 continues along the end tangent.
    d1 = traj.velocity(1.0)[0]
    np.testing.assert_allclose(traj.position(1.2)[0], t_p + 0.2 * d1, atol=1e-12)


def test_recovery_trajectory_signs_eq_3_86():
    r, c_p, c_n, v_n = np.array([0.05, 0, 0]), np.zeros(3), UP, np.array([1.0, 0, 0])
    traj = ex.recovery_trajectory(r, np.eye(3), v_n, c_p, c_n)
    k = np.linalg.norm(r - c_p)
    np.testing.assert_allclose(traj.velocity(0.0)[0], k * v_n, atol=1e-12)  # keeps going
    np.testing.assert_allclose(traj.velocity(1.0)[0], k * c_n, atol=1e-12)  # from below
    np.testing.assert_allclose(traj.orientation(1.0)[:, 2], -c_n, atol=1e-9)


def test_follow_step_tracks_trajectory_at_constant_speed():
    traj = ex.approach_trajectory(np.zeros(3), np.eye(3), -UP, [0.05, 0.0, 0.0], UP)
    p, R, tau, dt, v0 = np.array([0.0, 0.0, 0.002]), np.eye(3), 0.0, 0.01, 0.05
    err = []
    for _ in range(400):
        v, w, tau = ex.follow_step(traj, tau, p, R, v0, kp_pos=10.0, kp_ori=2.0)
        assert np.linalg.norm(v) == pytest.approx(v0)
        p = p + v * dt
        R = rotation_from_vector(w * dt) @ R
        err.append(np.linalg.norm(traj.position(tau)[0] - p))
        if tau >= 1.0:
            break
    assert tau >= 1.0
    assert max(err[20:]) < 2e-3  # tracks the curve within 2 mm after the start offset
    np.testing.assert_allclose(p, [0.05, 0, 0], atol=2e-3)


def _plane_exploration(strategy, n_contacts=25, seed=0):
    """Algorithm 1/2 on a bounded 16 cm plane (room for a ring of touches μ3 = 4 cm around the
    start): exact touches, estimate = the plane itself, GP variance from a squared-exponential
    GPIS fitted to the contacts."""
    xs = np.arange(-0.08, 0.0801, 0.005)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    cand = np.stack([X.ravel(), Y.ravel(), 0 * X.ravel()], 1)
    normals = np.tile(UP, (len(cand), 1))
    rng = np.random.default_rng(seed)
    params = ex.IgefParams()
    contacts = [np.zeros(3)]
    r, v_n = np.zeros(3), -UP
    steps = []

    class _Est:  # a GpisEstimate-like object: variance from an SE GPIS
        def __init__(self, pts):
            self.g = Gpis(kernel="squared_exponential", length_scale=0.02).fit(
                np.array(pts), np.tile(UP, (len(pts), 1))
            )

        def variance(self, x):
            return self.g.variance(x)

    for _ in range(n_contacts - 1):
        C = np.array(contacts)
        if strategy == "igef":
            near = np.linalg.norm(cand - r, axis=1) < params.R0
            ratings = np.full(len(cand), -1.0)
            ratings[near] = ex.igef_rating(cand[near], normals[near], C, r, v_n, np.eye(3), params)
        elif strategy == "gpv":
            ratings = ex.gpv_rating(_Est(contacts), cand)
        else:
            ratings = ex.rnd_rating(len(cand), rng)
        t = cand[ex.select_target(ratings, rng)]
        steps.append(np.linalg.norm(t - r))
        contacts.append(t)
        r, v_n = t, -UP
    return np.array(contacts), np.array(steps)


def test_plane_igef_short_steps_and_outward_spiral():
    c_igef, s_igef = _plane_exploration("igef", 25)
    c_gpv, s_gpv = _plane_exploration("gpv", 25)
    _, s_rnd = _plane_exploration("rnd", 25)
    assert s_igef.mean() < 0.5 * s_gpv.mean()  # Fig 3.26
    assert s_igef.mean() < 0.5 * s_rnd.mean()
    # Spiral: the first 12 touches turn one way round the start, by more than 270° ...
    ang = np.degrees(np.unwrap(np.arctan2(c_igef[1:13, 1], c_igef[1:13, 0])))
    d = np.diff(ang)
    assert np.all(d > 0) or np.all(d < 0)
    assert abs(ang[-1] - ang[0]) > 270
    # ... and move outwards: touches 7-12 lie farther out than touches 1-6, on average.
    radius = np.linalg.norm(c_igef[:, :2], axis=1)
    assert radius[7:13].mean() > radius[1:7].mean() + 0.01
    # No contact repeated.
    assert len(np.unique(np.round(c_igef, 6), axis=0)) == len(c_igef)


def test_termination_monitor_both_conditions():
    mon = ex.TerminationMonitor(target=0.8, patience=10)
    assert mon.update(0.3) is None
    for _ in range(9):
        assert mon.update(0.3) is None
    assert mon.update(0.3) == "stuck"
    mon = ex.TerminationMonitor()
    assert mon.update(0.5) is None
    assert mon.update(0.81) == "explored"
    with pytest.raises(ValueError, match="fraction"):
        mon.update(float("nan"))


def test_explored_fraction():
    pts = np.stack([np.linspace(0, 1, 101), np.zeros(101), np.zeros(101)], 1)
    assert ex.explored_fraction(pts, np.zeros((0, 3))) == 0.0
    assert ex.explored_fraction(pts, [[0.0, 0, 0]], r_E=0.1) == pytest.approx(10 / 101)


def test_package_re_exports_the_submodules_api():
    from vhdrake.core import rotations
    from vhdrake.exploration import candidates, rating, termination, trajectory

    for module in (candidates, rating, termination, trajectory, rotations):
        for name in ex.__all__:
            if hasattr(module, name):
                assert getattr(ex, name) is getattr(module, name), name
    assert set(ex.__all__) <= set(dir(ex))


def test_bad_inputs_named():
    with pytest.raises(ValueError, match="strategy"):
        ex.check_strategy("greedy")
    with pytest.raises(ValueError, match="t_p"):
        ex.approach_trajectory(np.zeros(3), np.eye(3), UP, [np.nan, 0, 0], UP)
    with pytest.raises(ValueError, match="v_n"):
        ex.approach_trajectory(np.zeros(3), np.eye(3), np.zeros(3), [1, 0, 0], UP)
    with pytest.raises(ValueError, match="sigma1"):
        ex.IgefParams(sigma1=-1.0)
    with pytest.raises(ValueError, match="ratings"):
        ex.select_target(np.array([1.0, np.nan]))
