"""Force closure, Ferrari–Canny ε (L1), and P(FC) under pose uncertainty (Weisz & Allen)."""

import dataclasses

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull, QhullError

from vhdrake.core.rotations import rotation_from_vector
from vhdrake.grasping import quality as q
from vhdrake.grasping.hand import HandModel
from vhdrake.grasping.sdf import MeshSdf

TOP = np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]])  # TCP z down, fingers along +x
CUBE = 0.05


@pytest.fixture(scope="module")
def hand():
    return HandModel()


@pytest.fixture(scope="module")
def cube():
    mesh = trimesh.creation.box((CUBE, CUBE, CUBE))
    return mesh, MeshSdf.from_mesh(mesh)


def top_grasp(hand, sdf, xy=(0.0, 0.0)):
    """TCP pose whose grasp centre point is above (x, y) of the cube, palm moved in to touch."""
    X = np.eye(4)
    X[:3, :3] = TOP
    X[:3, 3] = [xy[0], xy[1], 0.2]
    X[:3, 3] -= TOP @ hand.X_TG[:3, 3]
    settled, _, ok = hand.settle(sdf, X, advance=True)
    assert ok[0]
    return settled[0]


def test_two_opposing_fingertips_on_parallel_faces_are_in_force_closure():
    p = np.array([[0.025, 0.0, 0.0], [-0.025, 0.0, 0.0]])
    n = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    assert q.force_closure(p, n, np.zeros(3), mu=0.5, torque_scale=0.05)
    assert q.epsilon_l1(p, n, np.zeros(3), mu=0.5, torque_scale=0.05) > 0.0
    # Hard point contacts cannot resist a spin about the line through both contacts.
    assert not q.force_closure(p, n, np.zeros(3), mu=0.5, torque_scale=0.05, torsion=0.0)
    # Without friction two contacts never hold anything.
    assert not q.force_closure(p, n, np.zeros(3), mu=0.0, torque_scale=0.05)


def test_single_contact_is_not_in_force_closure():
    p, n = np.array([[0.025, 0.0, 0.0]]), np.array([[1.0, 0, 0]])
    assert not q.force_closure(p, n, np.zeros(3), mu=0.5)
    assert q.epsilon_l1(p, n, np.zeros(3), mu=0.5) == 0.0
    assert not q.force_closure(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(3))


def test_opposing_contacts_outside_friction_cone_are_not_in_force_closure():
    """Two contacts whose connecting line leaves both cones (μ = 0.5: half-angle 26.6°)."""
    p = np.array([[0.025, 0.0, 0.0], [-0.025, 0.0, 0.04]])
    n = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    assert not q.force_closure(p, n, np.zeros(3), mu=0.5, torque_scale=0.05)
    assert q.force_closure(p, n, np.zeros(3), mu=1.0, torque_scale=0.05)


def _hull_contains_origin(W):
    try:
        hull = ConvexHull(W)
    except QhullError:
        return False
    return bool(np.all(hull.equations[:, -1] < -1e-9))


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 5), st.integers(0, 2**31 - 1), st.sampled_from([0.2, 0.5, 1.0]))
def test_closure_test_agrees_with_hull(k, seed, mu):
    """The cheap NNLS test decides like the convex hull of the wrenches (random contacts on a
    sphere, so that both outcomes occur)."""
    rng = np.random.default_rng(seed)
    n = rng.normal(size=(k, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    p = 0.05 * n
    W = q.contact_wrenches(p, n, np.zeros(3), mu, torque_scale=0.05)
    hull = _hull_contains_origin(W)
    eps = q.epsilon_l1(p, n, np.zeros(3), mu, torque_scale=0.05)
    assert q.force_closure(p, n, np.zeros(3), mu, torque_scale=0.05) == hull
    assert (eps > 1e-9) == hull


def test_epsilon_invariant_to_object_translation(hand, cube):
    mesh, sdf = cube
    X = top_grasp(hand, sdf, (-0.005, 0.0))
    res = hand.close(sdf, X)
    eps = q.closing_epsilon(res, sdf)[0]
    assert eps > 0
    shift = np.array([0.3, -0.7, 1.1])
    moved = mesh.copy()
    moved.apply_translation(shift)
    sdf2 = MeshSdf.from_mesh(moved)
    X2 = X.copy()
    X2[:3, 3] += shift
    res2 = hand.close(sdf2, X2)
    assert q.closing_epsilon(res2, sdf2)[0] == pytest.approx(eps, rel=1e-6)
    # The contact-level function as well.
    p, n = res.contacts(0)
    assert q.epsilon_l1(p + shift, n, sdf.centre + shift, torque_scale=sdf.radius) == (
        pytest.approx(q.epsilon_l1(p, n, sdf.centre, torque_scale=sdf.radius), rel=1e-9)
    )


def test_centred_top_grasp_of_5cm_cube_is_robust(hand, cube):
    _, sdf = cube
    X = top_grasp(hand, sdf)
    p = q.force_closure_probability(hand, sdf, X, n_samples=32, rng=np.random.default_rng(4))
    assert p > 0.8


def test_grasp_10cm_off_the_object_never_closes(hand, cube):
    _, sdf = cube
    X = top_grasp(hand, sdf)
    off = X.copy()
    off[:3, 3] += X[:3, :3] @ np.array([0.0, 0.10, 0.0]) + np.array([0.0, 0.0, 0.02])
    assert q.force_closure_probability(hand, sdf, off, n_samples=16, rng=1) == 0.0
    far = X.copy()
    far[:3, 3] += [0.10 + CUBE, 0.0, 0.0]
    assert q.force_closure_probability(hand, sdf, far, n_samples=16, rng=1) == 0.0


def test_probability_batch_matches_single_and_is_seeded(hand, cube):
    _, sdf = cube
    X = np.stack([top_grasp(hand, sdf, xy) for xy in [(0.0, 0.0), (0.02, 0.0), (0.0, 0.02)]])
    a = q.force_closure_probabilities(hand, sdf, X, n_samples=8, rng=np.random.default_rng(2))
    b = q.force_closure_probabilities(hand, sdf, X, n_samples=8, rng=np.random.default_rng(2))
    np.testing.assert_array_equal(a, b)
    assert a.shape == (3,) and np.all((a >= 0) & (a <= 1))
    one = q.force_closure_probability(hand, sdf, X[0], n_samples=8, rng=np.random.default_rng(2))
    assert one == a[0]
    # Zero noise: every sample is the nominal grasp.
    p0 = q.force_closure_probabilities(hand, sdf, X, n_samples=4, sigma_pos=0, sigma_rot=0)
    nominal = q.closing_force_closure(hand.close(sdf, X, advance=True, max_travel=0.02), sdf)
    np.testing.assert_array_equal(p0, nominal.astype(float))


def test_bad_inputs_raise(hand, cube):
    _, sdf = cube
    p, n = np.array([[0.0, 0, 0.025]]), np.array([[0.0, 0, 1]])
    with pytest.raises(ValueError, match="NaN"):
        q.force_closure(p * np.nan, n, np.zeros(3))
    with pytest.raises(ValueError, match="shape"):
        q.force_closure(p, np.zeros((2, 3)), np.zeros(3))
    with pytest.raises(ValueError, match="normals"):
        q.epsilon_l1(p, np.zeros((1, 3)), np.zeros(3))
    with pytest.raises(ValueError, match="mu"):
        q.force_closure(p, n, np.zeros(3), mu=-1)
    with pytest.raises(ValueError, match="n_samples"):
        q.force_closure_probability(hand, sdf, np.eye(4), n_samples=0)
    with pytest.raises(ValueError, match="X_OG"):
        q.force_closure_probability(hand, sdf, np.full((4, 4), np.nan))
    with pytest.raises(ValueError, match="sigma"):
        q.force_closure_probability(hand, sdf, np.eye(4), sigma_pos=-1.0)


def test_enveloping_needs_a_palm_proximal_or_medial_contact(hand, cube):
    _, sdf = cube
    res = hand.close(sdf, top_grasp(hand, sdf)[None], advance=True, max_travel=0.02)
    links = np.array(res.links)
    assert list(links[res.distal]) == ["index3", "middle3", "ring3", "pinky3", "thumb2"]
    tips = res.mask & res.distal[None]
    assert tips.any()  # the closing touches with fingertips ...
    assert q.enveloping(res)[0] == bool((res.mask & ~tips).any())
    assert not q.enveloping(dataclasses.replace(res, mask=tips))[0]  # ... which alone do not
    with_palm = dataclasses.replace(res, mask=tips | (links == "palm0")[None])
    assert q.enveloping(with_palm)[0]
    assert not q.enveloping(dataclasses.replace(with_palm, valid=np.zeros(1, bool)))[0]


def test_enveloping_label_counts_a_subset_of_the_closures(hand, cube):
    _, sdf = cube
    X = np.stack([top_grasp(hand, sdf, xy) for xy in [(0.0, 0.0), (0.02, 0.0), (0.0, 0.02)]])
    kw = dict(n_samples=16, sigma_pos=0.01)
    p, env = q.force_closure_labels(hand, sdf, X, rng=np.random.default_rng(5), **kw)
    assert np.all(env <= p) and np.all(env >= 0)
    # P(FC) alone is the first label, from the same perturbations
    np.testing.assert_array_equal(
        q.force_closure_probabilities(hand, sdf, X, rng=np.random.default_rng(5), **kw), p
    )
    # Moved in until the palm touches the cube's top, every closure there envelops it.
    assert env[0] == p[0] > 0.5


def _merged_epsilon(p, n, center, torque_scale):
    """ε from Qhull's default (merged) hull: the reference of the unmerged one."""
    W = q.contact_wrenches(p, n, center, torque_scale=torque_scale)
    return max(0.0, float(np.min(-ConvexHull(W).equations[:, -1])))


def test_unmerged_hull_epsilon_equals_the_merged_hull_epsilon(hand, cube):
    # Box contacts are degenerate (many coplanar contacts, equal normals): where merging
    # matters most.
    _, sdf = cube
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(30):
        X = top_grasp(hand, sdf, rng.uniform(-0.01, 0.01, 2))
        X[:3, :3] = rotation_from_vector(rng.normal(0, 0.2, 3)) @ X[:3, :3]
        res = hand.close(sdf, X)
        p, n = res.contacts(0)
        eps = q.epsilon_l1(p, n, sdf.centre, torque_scale=sdf.radius)
        if eps > 0:
            checked += 1
            ref = _merged_epsilon(p, n, sdf.centre, sdf.radius)
            assert eps == pytest.approx(ref, rel=1e-9)
    assert checked >= 10
    for k in range(4, 15):  # contacts on a sphere: general position
        nrm = rng.normal(size=(k, 3))
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        eps = q.epsilon_l1(0.05 * nrm, nrm, np.zeros(3), torque_scale=0.05)
        assert eps == pytest.approx(_merged_epsilon(0.05 * nrm, nrm, np.zeros(3), 0.05), rel=1e-9)
