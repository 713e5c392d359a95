"""The table as an obstacle of the kinematic hand (planning and labels), and object names of
the candidate benchmark."""

import numpy as np
import pytest
import trimesh

from vhdrake import objects
from vhdrake.core.transforms import pose_inverse
from vhdrake.experiments.candidate_worker import planner_params
from vhdrake.experiments.tasks import CandidateTask
from vhdrake.grasping import quality as q
from vhdrake.grasping.candidates import (
    PlannerParams,
    candidate_poses,
    candidate_preshapes,
    plan_candidates,
)
from vhdrake.grasping.hand import HandModel
from vhdrake.grasping.sdf import MeshSdf
from vhdrake.grasping.support import SupportPlane

TOP = np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]])  # TCP z down, fingers along +x
SIDE = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])  # TCP z along +x, fingers up
CUBE = 0.05
TABLE = SupportPlane.table(-CUBE / 2)  # the cube (centred at 0) rests on it


@pytest.fixture(scope="module")
def hand():
    return HandModel()


@pytest.fixture(scope="module")
def sdf():
    return MeshSdf.from_mesh(trimesh.creation.box((CUBE, CUBE, CUBE)))


def pose(R, p):
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = R, p
    return X


def open_hand_heights(hand, X_OT, theta):
    """Heights above TABLE of every open-hand sample (minus its radius), palm box and wrist."""
    p, r = hand._open_points(theta)
    X_OP = X_OT @ pose_inverse(hand.X_PT)
    pts = np.vstack([p, hand.support_points]) @ X_OP[:3, :3].T + X_OP[:3, 3]
    return TABLE.height(pts) - np.r_[r, hand.support_clearance_radii(X_OP[None, :3, :3], TABLE)[0]]


def test_plane_in_another_frame_gives_the_same_heights():
    rng = np.random.default_rng(0)
    X_WF = pose(trimesh.transformations.random_rotation_matrix(rng.random(3))[:3, :3], [1, 2, 3])
    plane_W = SupportPlane.table(0.85)
    plane_F = plane_W.in_frame(X_WF)
    p_F = rng.normal(size=(10, 3))
    p_W = p_F @ X_WF[:3, :3].T + X_WF[:3, 3]
    np.testing.assert_allclose(plane_F.height(p_F), p_W[:, 2] - 0.85, atol=1e-12)
    assert np.allclose(SupportPlane.table(0.85, X_WF).normal, plane_F.normal)
    with pytest.raises(ValueError, match="normal"):
        SupportPlane(np.zeros(3), 0.0)


def test_settling_keeps_the_open_hand_out_of_the_table(hand, sdf):
    # From above, the open thumb (9 cm out of the palm) reaches the table before the palm
    # reaches the 5 cm cube: with the table the hand stops higher.
    X = pose(TOP, [0.0, 0.0, 0.25])
    X[:3, 3] -= TOP @ hand.X_TG[:3, 3]
    free, t_free, ok_free = hand.settle(sdf, X, advance=True)
    held, t_held, ok_held = hand.settle(sdf, X, advance=True, support=TABLE)
    assert ok_free[0] and ok_held[0]
    assert t_held[0] < t_free[0] - 0.01
    assert open_hand_heights(hand, held[0], None).min() >= -1e-3
    assert open_hand_heights(hand, free[0], None).min() < -0.01  # without: into the table
    # A horizontal approach at the cube's centre with the fingers up: the palm reaches ~9 cm
    # below the aim point, into the table, and cannot back out of it.
    side = pose(SIDE, [-0.2, 0.0, 0.0])
    side[:3, 3] -= SIDE @ hand.X_TG[:3, 3]
    assert hand.settle(sdf, side, advance=True)[2][0]
    assert not hand.settle(sdf, side, advance=True, support=TABLE)[2][0]


def test_digits_stop_on_the_table_without_contact(hand, sdf):
    X = pose(TOP, [0.0, 0.0, 0.25])
    X[:3, 3] -= TOP @ hand.X_TG[:3, 3]
    X = np.stack([X, X])
    res = hand.close(sdf, X, advance=True, preshape=[(0, 0), (0, 0.4)], support=TABLE)
    assert np.all(res.valid)
    for b in range(2):
        p, n = res.contacts(b)
        assert np.all(np.abs(sdf(p)) < 2e-3)  # contacts lie on the object, none on the table
        pts, r = hand.hand_points(res.theta[b])
        h = TABLE.height(pts @ res.X_OP[b, :3, :3].T + res.X_OP[b, :3, 3]) - r
        assert h.min() > -0.01  # at most one closing step into the table


def test_table_only_lowers_pfc(hand, sdf):
    X = pose(TOP, [0.0, 0.0, 0.25])
    X[:3, 3] -= TOP @ hand.X_TG[:3, 3]
    X, _, _ = hand.settle(sdf, X, advance=True, preshape=(0, 0.4))
    kw = dict(n_samples=16, rng=0, preshape=(0, 0.4))
    p_free = q.force_closure_probabilities(hand, sdf, X, **kw)[0]
    p_table = q.force_closure_probabilities(hand, sdf, X, support=TABLE, **kw)[0]
    assert p_table <= p_free


def test_object_names_take_library_names_sets_and_mesh_files(tmp_path):
    resolve = objects.resolve_object_names
    mesh = tmp_path / "my_box.stl"
    trimesh.creation.box((0.05, 0.06, 0.07)).export(mesh)
    names = resolve(["banana", "Box", str(mesh), "011_banana"])
    assert names == ["011_banana", "box", str(mesh.resolve())]
    assert len(resolve(["test"])) == 12
    with pytest.raises(ValueError, match="nope"):
        resolve(["nope"])
    with pytest.raises(FileNotFoundError):
        resolve([str(tmp_path / "missing.stl")])
    with pytest.raises(ValueError, match=r"'mug.glb': expected a mesh file ending in"):
        resolve(["mug.glb"])  # a file name, not an unknown library object


def test_candidate_task_planner_overrides():
    task = CandidateTask(
        object="box",
        orientation=0,
        seed=0,
        num_candidates=5,
        n_samples=4,
        planner={"aim_offsets": [[0.05, 0.0]], "standoff": 0.1},
    )
    p = planner_params(task)
    assert p.aim_offsets == ((0.05, 0.0),) and p.standoff == 0.1 and p.num_candidates == 5
    with pytest.raises(ValueError, match="bogus"):
        planner_params(CandidateTask.from_dict({**task.to_dict(), "planner": {"bogus": 1}}))
    with pytest.raises(ValueError, match="planner"):
        CandidateTask(object="box", orientation=0, seed=0, num_candidates=5, n_samples=4, planner=3)


# A grasp of a racquetball-sized sphere (r = 2.85 cm) resting on the table (TCP pose in the
# sphere's frame, m), planned with the table (``plan_candidates``, seed 0): the ring finger's
# distal segment meets the table first; stopped there it misses the ball, sliding on it
# reaches the ball.
_X_BALL = np.array(
    [
        [0.853, -0.0557, -0.5189, 0.0311],
        [-0.4885, -0.4352, -0.7563, -0.0033],
        [-0.1837, 0.8986, -0.3984, 0.0185],
        [0.0, 0.0, 0.0, 1.0],
    ]
)


def test_a_digit_stopped_by_the_table_slides_on_it():
    U, _, Vt = np.linalg.svd(_X_BALL[:3, :3])
    X = _X_BALL.copy()
    X[:3, :3] = U @ Vt
    ball = MeshSdf.from_mesh(trimesh.creation.icosphere(4, radius=0.0285))
    table = SupportPlane.table(-0.0285)
    slide, stop = HandModel(), HandModel(support_slide=False)
    res = {}
    for name, h in (("slide", slide), ("stop", stop)):
        r = h.close(ball, X, advance=True, max_travel=0.02, support=table)
        res[name] = {r.links[i] for i in np.flatnonzero(r.mask[0])}
        pts, rad = h.hand_points(r.theta[0])
        heights = table.height(pts @ r.X_OP[0, :3, :3].T + r.X_OP[0, :3, 3]) - rad
        assert heights.min() > -1e-3  # no digit in the table
        p, _ = r.contacts(0)
        assert np.all(np.abs(ball(p)) < 3e-3)
    # Stopped at the table, the ring finger makes no contact; sliding on, it reaches the ball.
    assert "ring3" not in res["stop"] and "ring3" in res["slide"]
    assert res["stop"] <= res["slide"]


def test_wrist_cylinder_reaches_below_its_axis_by_its_tilt():
    hand = HandModel()
    # armar6.sdf: ArmR8_Wri2_link's collision cylinder (r 4 cm) spans palm x −0.11 … −0.01 m.
    np.testing.assert_allclose(hand.support_points[8:10], [[-0.11, 0, 0], [-0.01, 0, 0]])
    level = np.eye(3)[None]  # palm x horizontal: the rim reaches a radius below the axis
    down = np.array([[[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]]])  # palm x down: end discs level
    r_down = hand.support_clearance_radii(down, TABLE)[0, 8:10]
    np.testing.assert_allclose(r_down, 0.0, atol=1e-12)
    np.testing.assert_allclose(hand.support_clearance_radii(level, TABLE)[0, 8:10], 0.04)
    old = HandModel(wrist_cylinder=False)
    np.testing.assert_allclose(old.support_clearance_radii(down, TABLE)[0, 8:], 0.04)


def test_a_closing_does_not_depend_on_the_other_hands_of_its_batch():
    # Digits of one batch reach the table at different closing steps; each slides on from its
    # own step (an earlier version restarted the later ones with the earliest: 2 of these
    # 100 banana grasps closed otherwise in the batch than alone).
    hand = HandModel.armar6_right()
    model = objects.load("011_banana")
    mesh = model.mesh.copy()
    mesh.apply_transform(objects.resting_pose(model, z_surface=0.0, yaw=0.3).GetAsMatrix4())
    table = SupportPlane.table(0.0)
    cands = plan_candidates(mesh, PlannerParams(num_candidates=100), hand, 0, support=table)
    sdf = MeshSdf.from_mesh(mesh)
    X, pre = candidate_poses(cands, "O"), candidate_preshapes(cands)
    batch = hand.close(sdf, X, preshape=pre, support=table)
    for i in range(len(X)):
        alone = hand.close(sdf, X[i : i + 1], preshape=pre[i : i + 1], support=table)
        assert np.array_equal(alone.theta[0], batch.theta[i]), i
        assert np.array_equal(alone.mask[0], batch.mask[i]), i
