"""Mesh objects (YCB and user files): repair, scaling, re-centring, CoACD collision, caching.

A source mesh is repaired (faces with repeated vertices and zero-volume double faces removed,
vertices merged, winding made outward), scaled, re-centred on its centre of mass and written
as OBJ into the cache, with ``meta.json`` holding the source → object transform. Collision is
the visual mesh declared convex (``"convex_hull"``) or CoACD convex pieces (``"coacd"``). Both
conversions run once per cache entry, under an inter-process lock.
"""

import json
import os
import re
import shutil
import tempfile
import warnings
from pathlib import Path

import numpy as np
import trimesh

from vhdrake.objects import cache
from vhdrake.objects.model import ObjectModel, Shape, frozen
from vhdrake.objects.validation import sanitize

MESH_SUFFIXES = (".obj", ".stl", ".ply")
_FILE_SUFFIX = re.compile(r"\.[A-Za-z][A-Za-z0-9]{0,7}$")  # ".glb", ".off": a file, not a name
SIZE_RANGE = (0.005, 2.0)  # m: the longest side of a graspable object (after scaling)
COACD_SETTINGS = dict(  # fast CoACD settings: 2–6 s per YCB object on one core
    threshold=0.1,
    max_convex_hull=16,
    preprocess_mode="auto",
    resolution=1000,
    mcts_nodes=10,
    mcts_iterations=60,
    mcts_max_depth=2,
    seed=0,
)


def looks_like_mesh_path(s: str) -> bool:
    """True when ``s`` names a file rather than a library object: a mesh suffix, any file
    suffix (so that ``mug.glb`` is told it is not a supported mesh), a directory separator or
    ``~``. Library names have no dots."""
    return bool(_FILE_SUFFIX.search(s)) or "/" in s or os.sep in s or s.startswith("~")


def repair(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Drop faces with repeated vertices and coincident double faces, merge vertices, orient
    outward; fills small holes of meshes that remain open."""
    F = np.asarray(mesh.faces)
    ok = (F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 0] != F[:, 2])
    F = F[ok]
    _, inverse, counts = np.unique(
        np.sort(F, axis=1), axis=0, return_inverse=True, return_counts=True
    )
    F = F[counts[inverse.reshape(-1)] == 1]
    out = trimesh.Trimesh(np.asarray(mesh.vertices, dtype=float), F, process=True)
    out.remove_unreferenced_vertices()
    if not out.is_watertight:
        trimesh.repair.fill_holes(out)
    if not out.is_winding_consistent:
        trimesh.repair.fix_winding(out)
    if out.is_watertight and out.volume < 0:
        out.invert()
    return out


def mass_frame(mesh: trimesh.Trimesh):
    """(volume, com, unit inertia about com) of a closed mesh, or of its hull if open."""
    body = mesh if mesh.is_watertight else mesh.convex_hull
    props = trimesh.triangles.mass_properties(body.triangles, density=1.0)
    return float(props["volume"]), np.asarray(props["center_mass"]), np.asarray(props["inertia"])


def _convert(path: Path, scale: float, recenter: bool, visual_path: Path, meta_path: Path):
    """Repair, scale and (optionally) re-centre the mesh file; write meta.json and visual.obj."""
    raw = read_mesh_file(path)
    check_size(path, np.ptp(raw.vertices, axis=0) * scale)
    mesh = repair(raw)
    with np.errstate(invalid="ignore", divide="ignore"):  # trimesh divides by a zero volume
        if mesh.is_watertight:
            volume = abs(float(mesh.volume))
        else:
            try:
                volume = float(mesh.convex_hull.volume)
            except Exception:  # qhull fails on flat or degenerate point sets
                volume = 0.0
    if not volume > 1e-12:
        raise ValueError(
            f"name_or_path: {str(path)!r} encloses no volume (a flat or open surface); "
            "expected a closed (watertight) triangle mesh"
        )
    T = np.eye(4)
    T[:3, :3] *= scale
    mesh.apply_transform(T)
    if recenter:
        _, com, _ = mass_frame(mesh)
        shift = np.eye(4)
        shift[:3, 3] = -com
        mesh.apply_transform(shift)
        T = shift @ T
    meta = {"source": str(path), "scale": scale, "T_object_source": T.tolist()}
    cache.atomic_write(meta_path, json.dumps(meta, indent=1).encode())
    cache.atomic_write(visual_path, cache.obj_bytes(mesh))


def read_mesh_file(path: Path) -> trimesh.Trimesh:
    """The triangle mesh in ``path``; ValueError naming the file if it is unreadable, empty or
    holds non-finite vertices."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            raw = trimesh.load(path, force="mesh")
    except Exception as err:  # trimesh raises IndexError, KeyError, ... on junk
        raise ValueError(
            f"name_or_path: cannot read {str(path)!r} as a {path.suffix} mesh "
            f"({type(err).__name__}: {err})"
        ) from None
    if not isinstance(raw, trimesh.Trimesh) or len(raw.faces) == 0:
        raise ValueError(f"name_or_path: {str(path)!r} holds no triangle mesh")
    if not np.all(np.isfinite(raw.vertices)):
        raise ValueError(f"name_or_path: {str(path)!r} has non-finite vertex coordinates")
    return raw


def check_size(path: Path, extents) -> None:
    """ValueError unless the longest side ``max(extents)`` (m) lies in :data:`SIZE_RANGE`
    (a mesh in millimetres reads 1000 × too large)."""
    size, (lo, hi) = float(np.max(extents)), SIZE_RANGE
    if not lo <= size <= hi:
        hint = "; is it in millimetres? scale it to metres" if size > hi else ""
        raise ValueError(
            f"name_or_path: {str(path)!r} is {size:.4g} m across (longest side, after scale); "
            f"expected an object between {lo} and {hi} m{hint}"
        )


def load_mesh_object(source, name, path, scale, density, mass, collision, recenter):
    """ObjectModel of the mesh file ``path`` (``source`` "ycb" or "file"); arguments as for
    :func:`vhdrake.objects.load`, already checked."""
    suffix = f"-s{float(scale)!r}{'' if recenter else '-raw'}"
    if source == "ycb":
        key = f"ycb-{cache.CACHE_VERSION}/{name}{suffix}"
    else:
        key = f"file-{cache.CACHE_VERSION}/{sanitize(name)}-{cache.file_digest(path)}{suffix}"
    folder = cache.cache_dir() / key
    visual_path, meta_path = folder / "visual.obj", folder / "meta.json"
    if not (visual_path.is_file() and meta_path.is_file()):
        with cache.entry_lock(folder):
            if not (visual_path.is_file() and meta_path.is_file()):  # no one else made it
                _convert(path, scale, recenter, visual_path, meta_path)
    meta = json.loads(meta_path.read_text())
    mesh = cache.read_obj(visual_path)
    watertight = bool(mesh.is_watertight)
    if not watertight:
        warnings.warn(
            f"{name}: mesh is not watertight after repair; mass properties use its convex hull",
            stacklevel=3,
        )
    volume, com, unit_inertia = mass_frame(mesh)
    if mass is not None:
        density = mass / volume
    if collision == "convex_hull":
        collision_shapes = (Shape("convex", path=str(visual_path)),)
    else:
        collision_shapes = coacd_shapes(mesh, folder)
    return ObjectModel(
        name=name,
        mesh=mesh,
        mass=density * volume,
        com=frozen(com),
        inertia=frozen(density * unit_inertia),
        density=density,
        volume=volume,
        source=source,
        params={"scale": scale, "path": str(path)},
        visual=(Shape("mesh", path=str(visual_path)),),
        collision=collision_shapes,
        T_object_source=frozen(np.asarray(meta["T_object_source"])),
        watertight=watertight,
    )


def coacd_shapes(mesh: trimesh.Trimesh, folder: Path) -> tuple[Shape, ...]:
    """CoACD convex pieces of ``mesh`` (cached in ``folder/collision-coacd-<settings hash>``)."""
    target = folder / f"collision-coacd-{cache.digest(COACD_SETTINGS)}"
    if not target.is_dir():
        with cache.entry_lock(target):
            if not target.is_dir():  # no one else made it while we waited
                _run_coacd(mesh, folder, target)
    pieces = sorted(target.glob("piece_*.obj"))
    return tuple(Shape("convex", path=str(p)) for p in pieces)


def _run_coacd(mesh: trimesh.Trimesh, folder: Path, target: Path) -> None:
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(mesh.vertices, mesh.faces), **COACD_SETTINGS)
    tmp = Path(tempfile.mkdtemp(dir=folder, prefix=".coacd-"))
    try:
        for i, (v, f) in enumerate(parts):
            piece = trimesh.Trimesh(v, f, process=True)
            (tmp / f"piece_{i:03d}.obj").write_bytes(cache.obj_bytes(piece))
        os.rename(tmp, target)
    except OSError:
        if not target.is_dir():
            raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
