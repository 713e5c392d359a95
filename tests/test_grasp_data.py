"""Grasp-metric training data: split guard, seeds, atomic storage, kill -9 / resume, CLI."""

import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from vhdrake import objects
from vhdrake.experiments import grasp_data_store as store
from vhdrake.experiments.grasp_data import (
    GraspDataConfig,
    GraspDataWorker,
    check_training_object,
    scene_task,
    training_pool,
)

ROOT = Path(__file__).resolve().parents[1]
APP = ROOT / "apps" / "generate_grasp_data.py"
# 3 small scenes: 20 candidates, 8 perturbations, a 16³ lattice, 0–1 touches, primitives.
SMALL = [
    "--scenes", "3", "--num_candidates", "20", "--n_samples", "8", "--lattice", "16",
    "--max_touches", "1", "--objects", "box", "sphere", "cylinder", "--workers", "0",
    "--no_progress",
]  # fmt: skip


def _config():
    return GraspDataConfig(
        num_candidates=20,
        n_samples=8,
        lattice=16,
        max_touches=1,
        objects=("box", "sphere", "cylinder"),
    )


def _run_app(args, **kw):
    return subprocess.run(
        [sys.executable, str(APP), *args], capture_output=True, text=True, cwd=ROOT, **kw
    )


# ------------------------------------------------------------------------- split guard
def test_split_guard_refuses_held_out_objects():
    held_out = set(objects.TEST_SET_YCB) | {
        s.name for s in objects.ROBOT_VALIDATION_SET.values() if s.name[0].isdigit()
    }
    for name in held_out:
        with pytest.raises(ValueError, match="test or robot-validation"):
            check_training_object(name)
        with pytest.raises(ValueError):
            training_pool([name])
    assert not held_out & set(training_pool())
    # The robot-validation boxes and profile are primitives: their shape is refused too.
    for spec in objects.ROBOT_VALIDATION_SET.values():
        if spec.name in objects.PRIMITIVES:
            with pytest.raises(ValueError, match="robot-validation"):
                check_training_object(spec.name, 1.0, dict(spec.params))
    check_training_object("box")  # the default box is a training shape
    check_training_object("011_banana")
    # Hundreds of drawn scenes: every one a checked training object, scale within ±20 %.
    config = GraspDataConfig()
    for i in range(300):
        t = scene_task(config, i, "/tmp/unused")
        check_training_object(t.object, t.scale, t.params)
        assert t.object not in held_out and 0.8 - 1e-9 <= t.scale <= 1.2 + 1e-9
        assert 0 <= t.n_touches <= 5
    assert scene_task(config, 7, "/x") == scene_task(config, 7, "/x")  # seed = (root, index)
    assert scene_task(config, 7, "/x") != scene_task(config, 8, "/x")


# ---------------------------------------------------------------------------- storage
def _fake_scene(n=5, index=3):
    arrays = {k: np.zeros((0, 3)) for k in ("visual_points", "visual_normals", "contact_points")}
    arrays.update(
        meta=store.encode_meta(dict(status="ok", num_candidates=n, num_touches=0)),
        visual_points=np.random.default_rng(0).normal(size=(10, 3)),
        contact_normals=np.zeros((0, 3)),
        free_points=np.zeros((0, 3)),
        free_distances=np.zeros(0),
        table_z=np.float64(0.85),
        X_WO=np.eye(4),
        X_WE=np.eye(4),
        lattice_origin=np.zeros(3),
        lattice_spacing=np.float64(0.01),
        lattice_potential=np.ones((4, 4, 4), np.float16),
        lattice_distance=np.ones((4, 4, 4), np.float16),
        pose_W=np.zeros((n, 3, 4)),
        pose_E=np.zeros((n, 3, 4), np.float32),
        preshape_tendon=np.zeros((n, 2), np.float32),
        preshape_id=np.zeros(n, np.uint8),
        planner=np.zeros(n, np.uint8),
        epsilon=np.arange(n, dtype=np.float32),
        pfc=np.linspace(0, 1, n).astype(np.float32),
        k_fc=np.arange(n, dtype=np.uint8),
        pfc_env=np.linspace(0, 0.5, n).astype(np.float32),
        k_fc_env=np.arange(n, dtype=np.uint8) // 2,
        scene_index=np.full(n, index, np.int32),
    )
    return arrays


def test_atomic_write_and_corrupt_files_are_named(tmp_path, monkeypatch):
    arrays = _fake_scene()
    path = store.write_scene(store.scene_path(tmp_path, 3), arrays)
    back = store.read_scene(path)
    assert back["meta"]["status"] == "ok"
    np.testing.assert_array_equal(back["pfc"], arrays["pfc"])

    # A writer that dies mid-write leaves no scene file (only a temporary, removed by scan).
    def boom(f, **kw):
        f.write(b"PK partial")
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez", boom)
    with pytest.raises(KeyboardInterrupt):
        store.write_scene(store.scene_path(tmp_path, 4), arrays)
    monkeypatch.undo()
    assert not store.scene_path(tmp_path, 4).exists()
    assert list((tmp_path / "scenes").glob(".scene_000004*.tmp"))
    # Truncated file, flipped byte (CRC), missing member: each named by path.
    data = path.read_bytes()
    trunc = store.scene_path(tmp_path, 5)
    trunc.write_bytes(data[: len(data) // 2])
    flipped = store.scene_path(tmp_path, 6)
    i = data.index(arrays["pfc"].tobytes())  # inside the pfc member's payload
    flipped.write_bytes(data[:i] + bytes([data[i] ^ 0xFF]) + data[i + 1 :])
    partial = store.scene_path(tmp_path, 7)
    np.savez(partial, **{k: v for k, v in arrays.items() if k != "epsilon"})
    for bad in (trunc, flipped, partial):
        with pytest.raises(store.CorruptSceneError, match=bad.name):
            store.read_scene(bad)
    done, corrupt = store.scan(tmp_path)
    assert sorted(done) == [3]
    assert sorted(p.name for p, _ in corrupt) == [trunc.name, flipped.name, partial.name]
    assert not list((tmp_path / "scenes").glob("*.tmp"))
    # A temporary file of another writer that still runs is left alone; a dead one's goes.
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    try:
        for proc in (live, dead):
            (tmp_path / "scenes" / f".scene_000008.{proc.pid}.tmp").write_bytes(b"PK partial")
        store.scan(tmp_path, verify=False)
        left = [p.name for p in (tmp_path / "scenes").glob("*.tmp")]
        assert left == [f".scene_000008.{live.pid}.tmp"]
    finally:
        live.kill()
        live.wait()
    with zipfile.ZipFile(path) as z:  # really a numpy zip: a CRC per member
        assert z.testzip() is None


def test_out_dir_inside_the_repository_is_refused():
    with pytest.raises(ValueError, match="inside the repository"):
        store.check_out_dir(ROOT / "data")
    assert store.check_out_dir("/tmp/somewhere") == Path("/tmp/somewhere").resolve()


# ------------------------------------------------------------- simulation: seeds, kill
@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted in-process run of the SMALL dataset."""
    sys.path.insert(0, str(APP.parent))
    try:
        import generate_grasp_data
    finally:
        sys.path.remove(str(APP.parent))
    out = tmp_path_factory.mktemp("reference")
    summary = generate_grasp_data.main(["--out", str(out), *SMALL])
    assert summary["scenes"] == 3 and not summary["errors"]
    return out


def _assert_same_scene(a: Path, b: Path):
    with np.load(a) as za, np.load(b) as zb:
        assert sorted(za.files) == sorted(zb.files) == sorted(store.SCENE_KEYS)
        for k in za.files:
            x, y = za[k], zb[k]
            assert x.dtype == y.dtype and x.shape == y.shape, k
            assert x.tobytes() == y.tobytes(), f"{a.name}: member {k} differs"


def test_one_scene_regenerates_alone(reference, tmp_path):
    meta = store.read_scene(store.scene_path(reference, 1))["meta"]
    assert meta["status"] == "ok" and meta["num_candidates"] > 0
    task = scene_task(_config(), 1, tmp_path)
    GraspDataWorker().run(task)
    _assert_same_scene(store.scene_path(reference, 1), store.scene_path(tmp_path, 1))
    manifest = store.read_manifest(reference)
    assert manifest["config_hash"] == _config().hash()
    assert manifest["scenes"] == 3 and manifest["state"] == "complete"


def test_the_planning_hand_is_part_of_the_dataset_config(monkeypatch):
    from vhdrake.experiments import grasp_data
    from vhdrake.grasping import hand

    config, digest = _config(), grasp_data.label_hand_digest()
    assert config.to_dict()["hand_model"] == digest and len(digest) == 12

    # Capsule axes from the joint to the segment's end (the planning hand before commit
    # 4bc3440; armar6.sdf is the same): another label model, so another dataset.
    def old_axes(digit):
        lengths = np.asarray(digit.lengths, dtype=float)
        return 0.0 * lengths, lengths

    monkeypatch.setattr(hand, "segment_axes", old_axes)
    grasp_data.label_hand_digest.cache_clear()
    try:
        assert grasp_data.label_hand_digest() != digest
        assert _config().hash() != config.hash()
    finally:
        grasp_data.label_hand_digest.cache_clear()


def test_enveloping_label_is_stored_from_the_same_closings(reference):
    rows = [store.read_scene(store.scene_path(reference, i)) for i in range(3)]
    k, k_env = (np.concatenate([r[key] for r in rows]) for key in ("k_fc", "k_fc_env"))
    assert np.all(k_env <= k) and k_env.any()  # a subset of the same perturbed closings
    np.testing.assert_allclose(np.concatenate([r["pfc_env"] for r in rows]), k_env / 8)  # 8 samples


def test_kill_9_then_resume_equals_an_uninterrupted_run(reference, tmp_path):
    out = tmp_path / "killed"
    proc = subprocess.Popen(
        [sys.executable, str(APP), "--out", str(out), *SMALL],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 60
    while not list((out / "scenes").glob("scene_*.npz")) and time.monotonic() < deadline:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = {int(p.stem.split("_")[1]): p.stat().st_mtime_ns for p in out.glob("scenes/*.npz")}
    assert 1 <= len(before) < 3, "the kill should land mid-run"
    # A torn scene (as from a disk fault) is reported by name and regenerated.
    missing = min(set(range(3)) - set(before))
    ref = store.scene_path(reference, missing).read_bytes()
    store.scene_path(out, missing).write_bytes(ref[: len(ref) // 3])
    res = _run_app(["--out", str(out), *SMALL, "--resume"], timeout=120)
    assert res.returncode == 0, res.stderr
    assert f"scene_{missing:06d}.npz" in res.stderr and "corrupt" in res.stderr
    for i in range(3):
        _assert_same_scene(store.scene_path(reference, i), store.scene_path(out, i))
    for i, mtime in before.items():  # finished scenes were not redone ...
        assert store.scene_path(out, i).stat().st_mtime_ns == mtime
    logs = sorted((out / "logs").glob("*.jsonl"))
    from vhdrake.experiments.runner import read_results

    redone = [r["result"]["index"] for r in read_results(logs[-1])]
    assert sorted(redone) == sorted(set(range(3)) - set(before))  # ... nor any twice
    assert store.read_manifest(out)["candidates"] == store.read_manifest(reference)["candidates"]


# ------------------------------------------------------------------------------- CLI
@pytest.mark.parametrize(
    "args, flag",
    [
        (["--out", str(ROOT / "data_here"), "--quick"], "--out"),
        (["--out", "/tmp/gd_cli", "--num_candidates", "0"], "--num_candidates"),
        (["--out", "/tmp/gd_cli", "--objects", "013_apple"], "--objects"),
        (["--out", "/tmp/gd_cli", "--objects", "no_such_thing"], "--objects"),
        (["--out", "/tmp/gd_cli", "--lattice", "1"], "--lattice"),
        (["--out", "/tmp/gd_cli", "--margin", "-1"], "--margin"),
        (["--out", "/tmp/gd_cli", "--planner_params", "{oops"], "--planner_params"),
        (["--quick"], "--out"),
    ],
)
def test_cli_bad_input_names_the_flag(args, flag):
    res = _run_app(args, timeout=60)
    assert res.returncode == 2, res.stderr
    assert flag in res.stderr and "Traceback" not in res.stderr
    assert not (ROOT / "data_here").exists()


def test_cli_refuses_a_foreign_dataset(reference):
    res = _run_app(["--out", str(reference), *SMALL], timeout=60)  # no --resume
    assert res.returncode == 2 and "--resume" in res.stderr
    changed = [a if a != "20" else "30" for a in SMALL]
    res = _run_app(["--out", str(reference), *changed, "--resume"], timeout=60)
    assert res.returncode == 2 and "--resume" in res.stderr and "config" in res.stderr
    assert "Traceback" not in res.stderr
