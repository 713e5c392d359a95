"""The object cache on disk: its location, atomic writes, OBJ files, digests, process locks.

Root: ``$VHDRAKE_CACHE`` or ``~/.cache/vhdrake/objects`` (read at call time). Every file is
written atomically (temporary file + rename), so a reader never sees half a file. Work that
creates a cache entry (mesh conversion, CoACD) runs under :func:`entry_lock`, an inter-process
file lock, so processes that share the cache (Ray actors, pytest workers) convert each mesh
once and never race on the same folder.
"""

import hashlib
import json
import os
from pathlib import Path

import filelock
import trimesh

# The objects' writer, by this name so that tests can patch it to count cache writes.
from vhdrake.core.files import write_atomic as atomic_write  # noqa: F401

CACHE_VERSION = "v2"  # bump when the processing of cached files changes
OBJ_DIGITS = 9  # decimals written to OBJ files (1 nm)
LOCK_TIMEOUT = 900.0  # s, longest wait for another process to finish the same cache entry


def cache_dir() -> Path:
    """Cache root: ``$VHDRAKE_CACHE`` if set, else ``~/.cache/vhdrake/objects``."""
    env = os.environ.get("VHDRAKE_CACHE")
    return Path(env).expanduser() if env else Path("~/.cache/vhdrake/objects").expanduser()


def entry_lock(entry: Path, timeout: float = LOCK_TIMEOUT) -> filelock.FileLock:
    """Inter-process lock guarding the creation of the cache entry ``entry`` (file or folder).

    The lock file is ``<parent>/.<name>.lock``. Use as ``with entry_lock(folder): ...`` and
    re-check inside whether another process created the entry meanwhile. Raises
    ``filelock.Timeout`` (naming the lock file) after ``timeout`` seconds.
    """
    entry.parent.mkdir(parents=True, exist_ok=True)
    return filelock.FileLock(entry.parent / f".{entry.name}.lock", timeout=timeout)


def obj_bytes(mesh: trimesh.Trimesh) -> bytes:
    """Wavefront OBJ text of ``mesh`` with vertex normals, :data:`OBJ_DIGITS` decimals."""
    text = trimesh.exchange.obj.export_obj(
        mesh,
        include_normals=True,  # Drake's renderers reject OBJ files without normals
        include_color=False,
        include_texture=False,
        digits=OBJ_DIGITS,
        header=None,
    )
    return text.encode()


def read_obj(path: Path) -> trimesh.Trimesh:
    """The OBJ at ``path`` exactly as written (no merging or re-ordering of vertices)."""
    mesh = trimesh.load(path, process=False, force="mesh")
    return trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)


def digest(*parts) -> str:
    """12 hex digits of the SHA-1 of ``parts`` as sorted JSON (cache keys of settings)."""
    return hashlib.sha1(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:12]


def file_digest(path: Path) -> str:
    """12 hex digits of the SHA-1 of the file's bytes (cache keys of user meshes)."""
    h = hashlib.sha1()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()[:12]
