"""Storage of the grasp-metric training data: one ``.npz`` per scene, a manifest per dataset.

Layout of a dataset directory (never inside the repository, :func:`check_out_dir`)::

    manifest.json              generator config, its hash, package version, split, counts
    scenes/scene_000042.npz    one scene (index 42), written atomically
    logs/run-<time>.jsonl      the runner's per-task records of each invocation (timings)

Why ``.npz`` (numpy's zip of ``.npy`` members, stored uncompressed): numpy is already a
dependency (zarr / HDF5 are not installed and would be new heavy dependencies), a scene is the
unit of work, of atomic writing and of regeneration, and a scene is small (~1.2 MB with a 64³
lattice) — 2 000 files are easy for any file system. Every member carries a CRC-32 that
``zipfile`` checks on reading, and a truncated file has no central directory, so a torn or
corrupt scene is always detected (:class:`CorruptSceneError`) and never silently read.
Members are read lazily by name, so scanning the ``meta`` member of every scene is cheap.

Scene members (W: world, m; E: the estimate's frame — origin at the GPIS mesh's centre, axes
of W, observable at test time; O: the ground-truth object frame, CoM origin):

* ``meta``: UTF-8 JSON (uint8 array): the task, status (``"ok"`` or why the scene has no
  candidates), the GPIS hyper-parameters (``GpisParams`` fields), pre-shape names.
* GPIS inputs to rebuild it exactly (float64): ``visual_points``/``visual_normals`` (S1),
  ``contact_points``/``contact_normals`` (S2), ``free_points``/``free_distances`` (the camera's
  free space with the priors), ``table_z`` (m); ``X_WO``, ``X_WE`` (4, 4).
* Dense feature lattice (float16, ``[i, j, k]`` at ``lattice_origin + lattice_spacing·(i, j,
  k)``, W): ``lattice_potential`` (GPIS mean, > 0 inside) and ``lattice_distance`` (m, to the
  nearest fused visual or tactile point).
* Candidates, one row each: ``pose_W`` (N, 3, 4) float64 (the TCP pose the label was computed
  from), ``pose_E`` (N, 3, 4) float32, ``preshape_tendon`` (N, 2) float32, ``preshape_id`` (N,)
  uint8 (index into ``meta.preshapes``), ``planner`` (N,) uint8 (:data:`PLANNER_IDS`),
  ``epsilon`` (N,) float32, ``pfc`` (N,) float32, ``k_fc`` (N,) uint8 (force-closure samples of
  ``n_samples``), ``pfc_env`` (N,) float32 and ``k_fc_env`` (N,) uint8 (the P(FC_env) variant
  from the same closings: force closure with a palm, proximal or medial contact),
  ``scene_index`` (N,) int32.
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from pathlib import Path

import numpy as np

from vhdrake.core.files import write_atomic

PLANNER_IDS = {"surface": 0, "skeleton": 1, "footprint": 2}
STORE_FORMAT = 2  # scene layout; 2 added the P(FC_env) columns pfc_env and k_fc_env
SCENE_GLOB = "scene_*.npz"
MANIFEST = "manifest.json"
CANDIDATE_KEYS = (
    "pose_W",
    "pose_E",
    "preshape_tendon",
    "preshape_id",
    "planner",
    "epsilon",
    "pfc",
    "k_fc",
    "pfc_env",
    "k_fc_env",
    "scene_index",
)
SCENE_KEYS = (
    "meta",
    "visual_points",
    "visual_normals",
    "contact_points",
    "contact_normals",
    "free_points",
    "free_distances",
    "table_z",
    "X_WO",
    "X_WE",
    "lattice_origin",
    "lattice_spacing",
    "lattice_potential",
    "lattice_distance",
    *CANDIDATE_KEYS,
)


class CorruptSceneError(ValueError):
    """A scene file that is truncated, fails its CRC, or lacks members; names the file."""


def repository_root() -> Path | None:
    """The source checkout this package runs from (the folder with ``pyproject.toml`` above
    ``vhdrake/``), or None for an installed package."""
    root = Path(__file__).resolve().parents[2]
    return root if (root / "pyproject.toml").is_file() else None


def check_out_dir(out) -> Path:
    """``out`` resolved; raises ValueError when it lies inside the repository (data stay out)."""
    path = Path(out).expanduser().resolve()
    root = repository_root()
    if root is not None and path.is_relative_to(root):
        raise ValueError(
            f"--out: {str(path)!r} lies inside the repository {str(root)!r}; "
            "datasets go outside it (e.g. /tmp/graspdata or ~/.cache/vhdrake/graspdata)"
        )
    return path


def scene_path(out, index: int) -> Path:
    return Path(out) / "scenes" / f"scene_{int(index):06d}.npz"


def config_hash(config: dict) -> str:
    """sha256 (first 16 hex digits) of the canonical JSON of ``config``."""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def encode_meta(meta: dict) -> np.ndarray:
    return np.frombuffer(json.dumps(meta, sort_keys=True).encode(), dtype=np.uint8)


def decode_meta(array: np.ndarray) -> dict:
    return json.loads(bytes(np.asarray(array, dtype=np.uint8)).decode())


def write_scene(path, arrays: dict) -> Path:
    """Write ``arrays`` (the members of :data:`SCENE_KEYS`) to ``path`` atomically: a temporary
    file in the same folder, flushed to disk, then ``os.replace``; a crash leaves either the
    old state or the complete file (and at most a ``.tmp`` file, removed by :func:`scan`)."""
    path = Path(path)
    if missing := [k for k in SCENE_KEYS if k not in arrays]:
        raise ValueError(f"arrays: missing scene members {missing}")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp")
    with open(tmp, "wb") as f:
        np.savez(f, **{k: np.asarray(v) for k, v in arrays.items()})
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def read_scene(path, keys=None, optional=()) -> dict:
    """Members ``keys`` (default all) of the scene at ``path``, and those of ``optional`` it
    has (members a later store format added), checked: raises :class:`CorruptSceneError`
    naming the file when it is truncated, fails a CRC or lacks a member of ``keys`` (candidate
    columns of unequal length included)."""
    path = Path(path)
    keys = SCENE_KEYS if keys is None else tuple(keys)
    try:
        with np.load(path, allow_pickle=False) as z:
            if missing := [k for k in keys if k not in z.files]:
                raise CorruptSceneError(f"{path}: missing members {missing}")
            keys += tuple(k for k in optional if k in z.files and k not in keys)
            out = {k: z[k] for k in keys}
    except CorruptSceneError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as err:
        raise CorruptSceneError(
            f"{path}: unreadable scene file ({type(err).__name__}: {err})"
        ) from err
    if "meta" in out:
        try:
            out["meta"] = decode_meta(out["meta"])
        except (UnicodeDecodeError, json.JSONDecodeError) as err:
            raise CorruptSceneError(f"{path}: bad meta member ({err})") from err
    lengths = {k: len(out[k]) for k in CANDIDATE_KEYS if k in out}
    if len(set(lengths.values())) > 1:
        raise CorruptSceneError(f"{path}: candidate columns of unequal length {lengths}")
    return out


def _writer_alive(tmp: Path) -> bool:
    """Whether the process that names the temporary file ``.<stem>.<pid>.tmp`` (see
    :func:`write_scene`) still runs on this machine: its file may be mid-write."""
    try:
        pid = int(tmp.name.split(".")[-2])
    except (IndexError, ValueError):
        return False
    if pid == os.getpid():
        return False  # this process writes one scene at a time, and is scanning now
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # it runs, under another user
    return True


def scan(out, verify: bool = True) -> tuple[dict[int, dict], list[tuple[Path, str]]]:
    """The finished scenes of a dataset: ``({index: meta}, [(corrupt file, message)])``.

    ``verify`` reads every member (all CRCs); otherwise only ``meta``. Leftover temporary
    files of a killed writer are deleted (those of a writer still running are left alone).
    Corrupt files are reported, not deleted."""
    folder = Path(out) / "scenes"
    done: dict[int, dict] = {}
    bad: list[tuple[Path, str]] = []
    if not folder.is_dir():
        return done, bad
    for tmp in folder.glob(".scene_*.tmp"):
        if not _writer_alive(tmp):
            tmp.unlink(missing_ok=True)
    for path in sorted(folder.glob(SCENE_GLOB)):
        try:
            index = int(path.stem.split("_")[1])
        except (IndexError, ValueError):
            bad.append((path, f"{path}: not a scene_<index>.npz name"))
            continue
        try:
            scene = read_scene(path, None if verify else ("meta",))
        except CorruptSceneError as err:
            bad.append((path, str(err)))
            continue
        done[index] = scene["meta"]
    return done, bad


def write_json_atomic(path, data: dict) -> Path:
    return write_atomic(path, json.dumps(data, indent=1, sort_keys=True))


def read_manifest(out) -> dict | None:
    path = Path(out) / MANIFEST
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: unreadable manifest ({err})") from err


def load_candidates(out) -> dict[str, np.ndarray]:
    """All candidate columns of a dataset concatenated (scenes in index order); raises
    :class:`CorruptSceneError` for the first corrupt scene."""
    parts: dict[str, list] = {k: [] for k in CANDIDATE_KEYS}
    for path in sorted((Path(out) / "scenes").glob(SCENE_GLOB)):
        scene = read_scene(path, CANDIDATE_KEYS)
        for k in CANDIDATE_KEYS:
            parts[k].append(scene[k])
    return {k: np.concatenate(v) if v else np.zeros(0) for k, v in parts.items()}
