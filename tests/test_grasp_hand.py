"""Kinematic planning hand: same geometry as the Drake model, tendon closing order, contacts."""

import numpy as np
import pytest
import trimesh
from pydrake.geometry import Capsule
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder

from vhdrake.control.tendon import finger_params, quasi_static_closing
from vhdrake.core.transforms import pose_inverse
from vhdrake.grasping.hand import HandModel
from vhdrake.grasping.sdf import MeshSdf
from vhdrake.robot import armar6 as A

TOP = np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]])  # TCP z down, fingers along +x


@pytest.fixture(scope="module")
def hand():
    return HandModel()


@pytest.fixture(scope="module")
def cube_sdf():
    return MeshSdf.from_mesh(trimesh.creation.box((0.05, 0.05, 0.05)))


def pose(R, p):
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = R, p
    return X


def test_geometry_matches_drake_model(hand):
    plant = MultibodyPlant(0.0)
    inst = A.add_armar6(plant, posture="zero")
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    rng = np.random.default_rng(3)
    theta = rng.uniform(0, np.pi / 2, hand.num_joints)
    for name, q in zip(hand.joint_names, theta, strict=True):
        plant.GetJointByName(name, inst).set_angle(ctx, q)
    palm = plant.GetBodyByName(A.palm_body_name("right"), inst).body_frame()
    X_WP = palm.CalcPoseInWorld(ctx).GetAsMatrix4()
    X_PT = (
        pose_inverse(X_WP)
        @ plant.GetFrameByName("right_tcp", inst).CalcPoseInWorld(ctx).GetAsMatrix4()
    )
    np.testing.assert_allclose(hand.X_PT, X_PT, atol=1e-9)
    k = 0
    for d in hand.digits:
        F = hand.digit_frames(d, theta[k : k + d.n_joints])
        for j, jname in enumerate(d.joint_names):
            link = plant.GetJointByName(jname, inst).child_body().body_frame()
            X = pose_inverse(X_WP) @ link.CalcPoseInWorld(ctx).GetAsMatrix4()
            np.testing.assert_allclose(F[j], X, atol=1e-9, err_msg=jname)
        k += d.n_joints


def test_segment_capsules_are_the_drake_collision_capsules(hand):
    """Each planning segment's capsule (axis ends, radius) is its link's collision capsule in
    armar6.sdf, at random joint angles: a planning hand 9 mm longer per fingertip touched
    objects that the simulated fingers missed."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    inst = A.add_armar6(plant, posture="zero")
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    ctx = plant.CreateDefaultContext()
    theta = np.random.default_rng(5).uniform(0, np.pi / 2, hand.num_joints)
    for name, q in zip(hand.joint_names, theta, strict=True):
        plant.GetJointByName(name, inst).set_angle(ctx, q)
    X_PW = plant.GetBodyByName(A.palm_body_name("right"), inst).EvalPoseInWorld(ctx).inverse()
    k = 0
    for d in hand.digits:
        pts = hand.digit_points(d, theta[k : k + d.n_joints])  # (n, s, 3) in P
        for j, jname in enumerate(d.joint_names):
            body = plant.GetJointByName(jname, inst).child_body()
            (gid,) = [
                g
                for g in plant.GetCollisionGeometriesForBody(body)
                if isinstance(inspector.GetShape(g), Capsule)
            ]
            shape = inspector.GetShape(gid)
            X_PG = X_PW @ body.EvalPoseInWorld(ctx) @ inspector.GetPoseInFrame(gid)
            half = X_PG.rotation().col(2) * shape.length() / 2
            ends = [X_PG.translation() - half, X_PG.translation() + half]
            a, b = pts[j, 0], pts[j, -1]
            if np.linalg.norm(ends[0] - a) > np.linalg.norm(ends[1] - a):
                ends = ends[::-1]
            np.testing.assert_allclose(np.array([a, b]), np.array(ends), atol=1e-9, err_msg=jname)
            assert shape.radius() == pytest.approx(d.radius), jname
        k += d.n_joints


def test_free_closing_follows_tendon_table(hand):
    d = hand.digits[1]
    s = np.linspace(0, 1, len(d.table))
    expect = np.array([quasi_static_closing(float(x), finger_params("middle")) for x in s[1:-1]])
    np.testing.assert_allclose(d.table[1:-1], expect, atol=1e-9)
    # Proximal first: at every step the proximal joint is at least as closed as the others.
    assert np.all(d.table[:, 0] >= d.table[:, 1] - 1e-12)
    far = MeshSdf.from_mesh(trimesh.creation.box((0.02, 0.02, 0.02)))
    res = hand.close(far, pose(TOP, [1.0, 1.0, 1.0])[None])
    np.testing.assert_allclose(res.theta[0], np.pi / 2)
    assert res.num_contacts[0] == 0


def test_blocked_proximal_lets_distal_joints_close(hand):
    """A bar under the proximal segments (palm frame P = world here) stops them; medial and
    distal joints keep closing beyond where the free closing had them."""
    plate = trimesh.creation.box((0.015, 0.02, 0.2))
    plate.apply_translation([0.1725, -0.035, 0.0])
    sdf = MeshSdf.from_mesh(plate)
    res = hand.close(sdf, hand.X_PT[None], advance=False)
    assert res.valid[0] and res.travel[0] == 0.0
    touched = {n for n, m in zip(res.links, res.mask[0], strict=True) if m}
    for i, d in enumerate(hand.digits[:3]):  # the pinky is shorter and sits further back
        th = res.theta[0, 3 * i : 3 * i + 3]
        assert f"{d.name}1" in touched, touched
        assert 0.05 < th[0] < np.pi / 2 - 0.3, (d.name, th)
        k = np.searchsorted(d.table[:, 0], th[0])  # free-closing step where it stopped
        assert th[2] > d.table[k, 2] + 0.1, (d.name, th, d.table[k])


def test_contacts_on_surface_and_no_penetration(hand, cube_sdf):
    rng = np.random.default_rng(0)
    X = np.stack([pose(TOP, [x, y, 0.2]) for x, y in rng.uniform(-0.03, 0.01, (12, 2))])
    X[:, :3, 3] -= X[:, :3, :3] @ hand.X_TG[:3, 3]
    res = hand.close(cube_sdf, X, advance=True)
    assert np.all(res.valid)
    assert np.all(res.num_contacts > 0)
    pts = res.points[res.mask]
    assert np.max(np.abs(cube_sdf(pts))) < 1.5e-3
    # Exact distance of the contacts to the cube surface.
    dist = np.abs(np.max(np.abs(pts), axis=1) - 0.025)
    assert np.max(dist) < 2e-3
    # Settled palm does not penetrate; fingers do not sink deeper than one closing step.
    for b in range(len(X)):
        p, r = hand.hand_points(res.theta[b])
        p_O = p @ res.X_OP[b, :3, :3].T + res.X_OP[b, :3, 3]
        assert np.max(cube_sdf(p_O) + r) < 0.01


def test_settle_backs_out_and_advances(hand, cube_sdf):
    inside = pose(TOP, [0.0, 0.0, -0.03])  # palm face 1.3 cm inside the cube
    above = pose(TOP, [0.0, 0.0, 0.25])
    X, t, ok = hand.settle(cube_sdf, np.stack([inside, above]), advance=True)
    assert np.all(ok)
    assert t[0] < 0 < t[1]
    p, r = hand._open_points()
    for b in range(2):
        X_OP = X[b] @ pose_inverse(hand.X_PT)
        clearance = np.min(-cube_sdf(p @ X_OP[:3, :3].T + X_OP[:3, 3]) - r)
        assert -1e-6 <= clearance < 2e-3
    _, _, ok = hand.settle(cube_sdf, pose(TOP, [0.3, 0.0, 0.2]), advance=True)
    assert not ok[0]  # aiming beside the cube touches nothing


def test_batch_equals_single(hand, cube_sdf):
    rng = np.random.default_rng(1)
    X = np.stack([pose(TOP, [x, y, 0.03]) for x, y in rng.uniform(-0.04, 0.04, (6, 2))])
    batch = hand.close(cube_sdf, X, advance=True)
    for b in range(len(X)):
        one = hand.close(cube_sdf, X[b], advance=True)
        np.testing.assert_allclose(one.theta[0], batch.theta[b])
        np.testing.assert_array_equal(one.mask[0], batch.mask[b])


def test_bad_poses_raise(hand, cube_sdf):
    bad = np.eye(4)
    bad[0, 3] = np.nan
    with pytest.raises(ValueError, match="X_OT"):
        hand.close(cube_sdf, bad)
    with pytest.raises(ValueError, match="X_OT"):
        hand.close(cube_sdf, np.zeros((0, 4, 4)))
    with pytest.raises(ValueError, match="orthonormal"):
        hand.close(cube_sdf, 2 * np.eye(4))
    with pytest.raises(ValueError, match="mesh"):
        MeshSdf.from_mesh("not a mesh")
