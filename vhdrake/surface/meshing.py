"""Zero level sets of an implicit surface potential on a regular grid (marching cubes).

The potential ``f`` is any callable taking (M, 3) points (m) to (M,) values, ``f > 0`` inside
and ``f < 0`` outside (e.g. :meth:`vhdrake.surface.gpis.Gpis.mean`); normals are unit outward
normals. Positions are in whatever frame the potential uses (usually the world frame W).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import trimesh

Potential = Callable[[np.ndarray], np.ndarray]  # (M, 3) points, m → (M,) values


def grid_values(mean: Potential, bounds, resolution) -> tuple[np.ndarray, tuple, np.ndarray]:
    """``mean`` on a regular grid: (values (nx, ny, nz), axes, spacing (3,) m)."""
    lo, hi, shape = grid_spec(bounds, resolution)
    axes = tuple(np.linspace(lo[i], hi[i], shape[i]) for i in range(3))
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    values = mean(pts).reshape(shape)
    spacing = (hi - lo) / (np.asarray(shape) - 1)
    return values, axes, spacing


def zero_level_mesh(
    mean: Potential, surface_normals: Potential, bounds, resolution=40, support=None
) -> trimesh.Trimesh:
    """Zero level set of ``mean`` by marching cubes, vertex normals from ``surface_normals``
    ((M, 3) → (M, 3) unit outward). Arguments and result as :meth:`vhdrake.surface.gpis.Gpis.mesh`.
    """
    from skimage.measure import marching_cubes

    values, axes, spacing = grid_values(mean, bounds, resolution)
    if support is not None:
        n, d = support_plane(support)
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
        values = np.minimum(values, grid @ n - d)
    if not (values.min() < 0.0 < values.max()):
        raise ValueError(
            "bounds: the estimated surface (f = 0) does not pass through the grid "
            f"(f ranges over [{values.min():.3g}, {values.max():.3g}])"
        )
    verts, faces, _, _ = marching_cubes(values, level=0.0, spacing=tuple(spacing))
    verts += np.array([axes[0][0], axes[1][0], axes[2][0]])
    normals = surface_normals(verts)
    if support is not None:  # vertices on the cap face the support
        on_cap = verts @ n - d < 0.5 * float(np.min(spacing))
        cap_wins = (verts @ n - d) < mean(verts)
        normals[on_cap & cap_wins] = -n
    mesh = trimesh.Trimesh(verts, faces, vertex_normals=normals, process=False)
    # Orient faces outwards: face normals must agree with the potential's outward normals.
    if (
        len(faces)
        and np.sum(np.einsum("ij,ij->i", mesh.face_normals, _face_mean(normals, faces))) < 0
    ):
        mesh = trimesh.Trimesh(verts, faces[:, ::-1], vertex_normals=normals, process=False)
    return mesh


def support_plane(support) -> tuple[np.ndarray, float]:
    """Validate a plane ``(n (3,), d m)`` and scale it so that ``‖n‖ = 1``."""
    try:
        n, d = support
        n = np.asarray(n, dtype=np.float64).reshape(3)
        d = float(d)
    except (TypeError, ValueError) as err:
        raise ValueError(
            f"support: expected a plane (unit normal (3,), offset m), got {support!r}"
        ) from err
    if not (np.all(np.isfinite(n)) and np.isfinite(d)) or np.linalg.norm(n) < 1e-9:
        raise ValueError(
            f"support: expected a finite plane with a non-zero normal, got {support!r}"
        )
    length = float(np.linalg.norm(n))
    return n / length, d / length


def _face_mean(vertex_values: np.ndarray, faces: np.ndarray) -> np.ndarray:
    return vertex_values[faces].mean(axis=1)


def grid_spec(bounds, resolution) -> tuple[np.ndarray, np.ndarray, tuple[int, int, int]]:
    """Validate grid ``bounds`` (2, 3) m and ``resolution`` (int or 3 ints ≥ 3):
    (lower corner, upper corner, samples per axis)."""
    b = np.asarray(bounds, dtype=np.float64)
    if b.shape != (2, 3) or not np.all(np.isfinite(b)):
        raise ValueError(f"bounds: expected a finite (2, 3) array [lower, upper], got {b.shape}")
    lo, hi = b
    if np.any(hi <= lo):
        raise ValueError("bounds: upper corner must exceed the lower corner on every axis")
    res = np.broadcast_to(np.asarray(resolution), (3,))
    if not np.all(np.equal(np.mod(res, 1), 0)) or np.any(res < 3):
        raise ValueError(f"resolution: expected integer samples per axis ≥ 3, got {resolution}")
    return lo, hi, tuple(int(r) for r in res)
