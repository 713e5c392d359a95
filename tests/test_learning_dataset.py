"""Grasp dataset of the learned metric: loading, corrupt scenes, split by object, batches.

``make_synthetic_dataset`` (also used by the other ``test_learning_*`` files) writes a tiny
dataset in the store's format: spheres of different radii seen as point clouds with normals,
the real GPIS, a small feature lattice, random candidate poses with a synthetic label.
"""

from __future__ import annotations

import numpy as np
import pytest

from vhdrake.experiments import grasp_data_store as store
from vhdrake.learning.dataset import GraspDataset, validate_lattice_features
from vhdrake.learning.features import FeatureParams, feature_lattice
from vhdrake.surface.estimate import GpisParams, estimate_surface
from vhdrake.surface.gpis import fibonacci_sphere


def random_rotations(rng, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


def sphere_scene(index: int, name: str, radius: float, n_cand: int, lattice: int, rng) -> dict:
    """One scene of the store's format: a sphere of ``radius`` m at a random centre."""
    centre = np.array([0.6, -0.15, 0.9]) + rng.uniform(-0.05, 0.05, 3)
    normals = fibonacci_sphere(60)
    points = centre + radius * normals
    gpis = GpisParams()
    est = estimate_surface(points, normals, np.zeros((0, 3)), np.zeros((0, 3)), gpis)
    X_WE = np.eye(4)
    X_WE[:3, 3] = centre
    R = random_rotations(rng, n_cand)
    # TCPs a few cm off the surface, approaching (z axis) roughly towards the centre
    dirs = fibonacci_sphere(n_cand)[rng.permutation(n_cand)]
    t = centre + (radius + rng.uniform(0.0, 0.06, n_cand))[:, None] * dirs
    pose_W = np.concatenate([R, t[:, :, None]], axis=2)
    pose_E = pose_W.copy()
    pose_E[:, :, 3] -= centre
    toward = np.einsum("ni,ni->n", R[:, :, 2], -dirs)
    pfc = np.clip(0.5 + 0.5 * toward, 0, 1).astype(np.float32)
    meta = dict(
        task=dict(index=index, object=name),
        status="ok",
        num_candidates=n_cand,
        num_touches=0,
        gpis_params={k: getattr(gpis, k) for k in gpis.__dataclass_fields__},
        preshapes=["a", "b"],
    )
    empty3 = np.zeros((0, 3))
    return dict(
        meta=store.encode_meta(meta),
        visual_points=points,
        visual_normals=normals,
        contact_points=empty3,
        contact_normals=empty3,
        free_points=empty3,
        free_distances=np.zeros(0),
        table_z=np.float64(0.7),
        X_WO=np.eye(4),
        X_WE=X_WE,
        **feature_lattice(est, points, lattice, 0.15),
        pose_W=pose_W,
        pose_E=pose_E.astype(np.float32),
        preshape_tendon=rng.uniform(0, 0.3, (n_cand, 2)).astype(np.float32),
        preshape_id=np.zeros(n_cand, np.uint8),
        planner=np.zeros(n_cand, np.uint8),
        epsilon=rng.uniform(0, 0.1, n_cand).astype(np.float32),
        pfc=pfc,
        k_fc=np.rint(pfc * 16).astype(np.uint8),
        pfc_env=(pfc / 2).astype(np.float32),
        k_fc_env=np.rint(pfc * 8).astype(np.uint8),
        scene_index=np.full(n_cand, index, np.int32),
    )


def make_synthetic_dataset(out, n_scenes: int = 4, n_cand: int = 40, lattice: int = 24):
    """Scenes 0…n_scenes-1, objects ``obj_<i % 3>`` (so objects repeat), radii 3–8 cm."""
    rng = np.random.default_rng(42)
    for i in range(n_scenes):
        radius = 0.03 + 0.05 * i / max(n_scenes - 1, 1)
        scene = sphere_scene(i, f"obj_{i % 3}", radius, n_cand, lattice, rng)
        store.write_scene(store.scene_path(out, i), scene)
    return out


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    return make_synthetic_dataset(tmp_path_factory.mktemp("learning_data"), n_scenes=5)


def test_load_reads_every_scene_and_batches_have_the_model_shapes(data_dir):
    ds = GraspDataset.load(data_dir, reader=store.read_scene)
    assert len(ds.scene_ids) == 5 and len(ds) == 200
    assert ds.objects == ["obj_0", "obj_1", "obj_2", "obj_0", "obj_1"]
    b = ds.batch(np.array([0, 41, 199]))
    assert b.grid.shape == (3, 2, 32, 32, 32) and b.grid.dtype.is_floating_point
    assert b.pose.shape == (3, 3, 4) and b.preshape.shape == (3, 2) and b.label.shape == (3, 1)
    assert float(b.grid.min()) >= 0 and float(b.grid.max()) <= 1
    # the grasps sit at the surface: near points (distance channel) and the zero level set
    assert float(b.grid[:, 0].max()) > 0.8 and float(b.grid[:, 1].max()) > 0.6
    np.testing.assert_array_equal(b.label.numpy()[:, 0], ds.pfc[[0, 41, 199]])
    # both labels for a network with the P(FC_env) head, in the order asked for
    both = ds.batch(np.array([0, 41, 199]), ("pfc", "pfc_env")).label.numpy()
    np.testing.assert_array_equal(both, np.stack([ds.pfc, ds.pfc_env], 1)[[0, 41, 199]])
    np.testing.assert_allclose(ds.pfc_env, ds.pfc / 2)  # as sphere_scene stores them
    with pytest.raises(ValueError, match="label"):
        ds.labels([0], ("epsilon",))


def test_a_scene_without_the_p_fc_env_column_loads_for_the_p_fc_head_only(data_dir, tmp_path):
    """A scene of the first store format (no pfc_env member) is not corrupt: P(FC) batches
    read it, a P(FC_env) label of its rows is refused naming the scene."""
    for i in range(2):
        z = dict(np.load(store.scene_path(data_dir, i)))
        if i == 1:
            del z["pfc_env"], z["k_fc_env"]
        path = store.scene_path(tmp_path, i)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, **z)
    ds = GraspDataset.load(tmp_path, reader=store.read_scene)
    assert ds.corrupt == [] and len(ds) == 80
    assert ds.batch(np.array([0, 79])).label.shape == (2, 1)
    assert ds.labels([0, 39], ("pfc", "pfc_env")).shape == (2, 2)  # scene 0 has both
    with pytest.raises(ValueError, match="scene_0*1.*no pfc_env"):
        ds.labels([0, 40], ("pfc", "pfc_env"))


def test_corrupt_scene_is_reported_by_name_and_skipped(data_dir, tmp_path):
    for i in range(3):
        src = store.scene_path(data_dir, i)
        dst = store.scene_path(tmp_path, i)
        dst.parent.mkdir(parents=True, exist_ok=True)
        data = src.read_bytes()
        dst.write_bytes(data if i != 1 else data[: len(data) // 2])  # scene 1 truncated
    ds = GraspDataset.load(tmp_path, reader=store.read_scene)
    assert ds.scene_ids == [0, 2]
    assert [name for name, _ in ds.corrupt] == ["scene_000001.npz"]
    assert "scene_000001.npz" in ds.corrupt[0][1]
    with pytest.raises(ValueError, match="no scenes/ folder"):
        GraspDataset.load(tmp_path / "nothing", reader=store.read_scene)


def test_split_holds_out_whole_objects_deterministically(data_dir):
    ds = GraspDataset.load(data_dir, reader=store.read_scene)
    a, b = ds.split(0.3, seed=3), ds.split(0.3, seed=3)
    np.testing.assert_array_equal(a.val, b.val)
    row_obj = np.asarray(ds.objects)[ds.scene]
    assert not set(row_obj[a.train]) & set(row_obj[a.val])
    assert set(row_obj[a.val]) == set(a.val_objects) and a.train_objects
    assert len(a.train) + len(a.val) == len(ds) and len(a.val) >= 0.3 * len(ds)
    seeds = {tuple(ds.split(0.3, seed=s).val_objects) for s in range(8)}
    assert len(seeds) > 1  # the seed chooses the held-out objects


def test_lattice_features_match_exact_features(data_dir):
    ds = GraspDataset.load(data_dir, reader=store.read_scene, params=FeatureParams(size=16))
    r = validate_lattice_features(ds, store.read_scene, num_grasps=40, seed=0)
    assert r["grasps"] == 40
    # a 24³ lattice (~1.4 cm spacing here) resampled trilinearly: small mean error
    for ch in ("distance", "potential"):
        assert r[ch]["mean_error"] < 0.02, r
        assert r[ch]["max_error"] < 0.3, r
    assert r["distance"]["outside_mean_exact"] == 0.0  # truncated distance: exact outside
