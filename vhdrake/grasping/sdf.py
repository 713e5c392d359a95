"""Grid signed distance field of a triangle mesh for fast, vectorised hand–object queries.

``MeshSdf.from_mesh(mesh)`` samples the exact signed distance of ``mesh`` (libigl, via
:func:`vhdrake.objects.signed_distance`) on a regular grid once; queries then interpolate it
trilinearly (a compiled numba kernel, ~20–30 ns per point: 7–10× faster than
``scipy.ndimage.map_coordinates``). Sign
convention as everywhere in vhdrake (GPIS, eq 3.5): **positive inside**, negative outside.
All positions are in the mesh's frame (whatever frame its vertices are in), metres.

Outside the grid the value is the clamped grid value minus the distance to the grid box, a
lower bound of the true value that keeps the sign right far from the object.
"""

from __future__ import annotations

import numba
import numpy as np
import trimesh

from vhdrake import objects


def _mesh_arg(mesh) -> trimesh.Trimesh:
    if isinstance(mesh, objects.ObjectModel):
        mesh = mesh.mesh
    if not isinstance(mesh, trimesh.Trimesh):
        raise ValueError(
            f"mesh: expected a trimesh.Trimesh or ObjectModel, got {type(mesh).__name__}"
        )
    if len(mesh.faces) == 0 or not np.all(np.isfinite(mesh.vertices)):
        raise ValueError("mesh: expected a non-empty triangle mesh with finite vertices")
    return mesh


def mesh_centre(mesh: trimesh.Trimesh) -> np.ndarray:
    """Reference point for wrench torques (m): the centre of mass of a watertight mesh with
    positive volume, else the area-weighted surface centroid. Moves with the mesh."""
    if mesh.is_watertight and mesh.volume > 1e-9:
        return np.asarray(mesh.center_mass, dtype=float)
    return np.asarray(mesh.triangles_center.T @ mesh.area_faces / mesh.area, dtype=float)


@numba.njit(cache=True, nogil=True, inline="always")
def field_at(values, origin, inv_spacing, px, py, pz):  # pragma: no cover (compiled)
    """The grid field ``values`` interpolated trilinearly at the point (px, py, pz); outside
    the grid the value at the nearest grid point minus the distance to it. ``origin``: node
    (0, 0, 0); ``inv_spacing``: 1 / grid step. Compiled (numba), for kernels that query
    points one by one. A non-finite point gives NaN (never an index outside the grid)."""
    if not (np.isfinite(px) and np.isfinite(py) and np.isfinite(pz)):
        return np.nan
    nx, ny, nz = values.shape
    x = (px - origin[0]) * inv_spacing
    y = (py - origin[1]) * inv_spacing
    z = (pz - origin[2]) * inv_spacing
    ex = min(x, 0.0) + max(x - (nx - 1.0), 0.0)  # grid steps outside the box, per axis
    ey = min(y, 0.0) + max(y - (ny - 1.0), 0.0)
    ez = min(z, 0.0) + max(z - (nz - 1.0), 0.0)
    x, y, z = x - ex, y - ey, z - ez
    i, j, l = min(int(x), nx - 2), min(int(y), ny - 2), min(int(z), nz - 2)
    tx, ty, tz = x - i, y - j, z - l
    c00 = values[i, j, l] * (1 - tx) + values[i + 1, j, l] * tx
    c10 = values[i, j + 1, l] * (1 - tx) + values[i + 1, j + 1, l] * tx
    c01 = values[i, j, l + 1] * (1 - tx) + values[i + 1, j, l + 1] * tx
    c11 = values[i, j + 1, l + 1] * (1 - tx) + values[i + 1, j + 1, l + 1] * tx
    c0 = c00 * (1 - ty) + c10 * ty
    c1 = c01 * (1 - ty) + c11 * ty
    return c0 * (1 - tz) + c1 * tz - np.sqrt(ex * ex + ey * ey + ez * ez) / inv_spacing


@numba.njit(cache=True, nogil=True)
def _trilinear(values, origin, inv_spacing, points, out):  # pragma: no cover (compiled)
    for k in range(points.shape[0]):
        out[k] = field_at(values, origin, inv_spacing, points[k, 0], points[k, 1], points[k, 2])
    return out


class MeshSdf:
    """Signed distance grid of one mesh (positive inside, m).

    Attributes:
        origin: (3,) position of grid node (0, 0, 0), m.
        spacing: grid step, m.
        values: (nx, ny, nz) signed distances at the nodes, m.
        mesh: the source mesh.
        centre: (3,) torque reference point (see :func:`mesh_centre`), m.
        radius: max distance of a vertex from ``centre`` (torque scale of the ε metric), m.
    """

    def __init__(self, mesh: trimesh.Trimesh, origin, spacing: float, values: np.ndarray):
        self.mesh = mesh
        self.origin = np.asarray(origin, dtype=float)
        if self.origin.shape != (3,) or not np.all(np.isfinite(self.origin)):
            raise ValueError(f"origin: expected 3 finite coordinates in m, got {origin!r}")
        self.spacing = float(spacing)
        if not (np.isfinite(self.spacing) and self.spacing > 0):
            raise ValueError(f"spacing: expected a positive grid step in m, got {spacing!r}")
        self.values = np.ascontiguousarray(values, dtype=float)
        if self.values.ndim != 3 or min(self.values.shape) < 2:
            raise ValueError(f"values: expected a grid of ≥ 2 nodes per axis, got {values.shape}")
        self.centre = mesh_centre(mesh)
        self.radius = float(np.max(np.linalg.norm(mesh.vertices - self.centre, axis=1)))

    @classmethod
    def from_mesh(
        cls,
        mesh,
        spacing: float | None = None,
        padding: float = 0.06,
        band: float = 0.02,
        coarse_factor: int = 4,
    ) -> MeshSdf:
        """Samples the signed distance of ``mesh`` on a grid (narrow band exact).

        The exact distance (libigl) is computed on a grid ``coarse_factor`` times coarser and
        on the fine nodes whose coarse estimate lies within ``band`` m (plus the coarse cell
        diagonal) of the surface; the other fine nodes, farther out, take the interpolated
        coarse value (the distance is 1-Lipschitz, so that is accurate enough away from the
        surface, where the hand only asks "how far").

        Args:
            mesh: ``trimesh.Trimesh`` or ``ObjectModel`` (its ``mesh``, object frame).
            spacing: grid step in m; default max(3 mm, longest box side / 80).
            padding: margin around the mesh's bounding box in m (the open hand reaches out).
            band: half-width of the exact band around the surface, m.
            coarse_factor: coarse grid step in fine steps (1 = everything exact).
        """
        mesh = _mesh_arg(mesh)
        lo, hi = np.asarray(mesh.bounds[0]), np.asarray(mesh.bounds[1])
        if spacing is None:
            spacing = max(0.003, float(np.max(hi - lo)) / 80.0)
        if not (np.isfinite(spacing) and spacing > 0):
            raise ValueError(f"spacing: expected a positive grid step in m, got {spacing}")
        if not (isinstance(coarse_factor, int) and coarse_factor >= 1):
            raise ValueError(f"coarse_factor: expected an integer ≥ 1, got {coarse_factor!r}")
        origin = lo - padding
        n = np.ceil((hi + padding - origin) / spacing).astype(int) + 1
        n = ((n - 1 + coarse_factor - 1) // coarse_factor) * coarse_factor + 1
        axes = [origin[i] + spacing * np.arange(n[i]) for i in range(3)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        if coarse_factor == 1:
            return cls(mesh, origin, spacing, objects.signed_distance(mesh, grid).reshape(n))
        nc = (n - 1) // coarse_factor + 1
        cgrid = np.stack(
            np.meshgrid(*[a[::coarse_factor] for a in axes], indexing="ij"), axis=-1
        ).reshape(-1, 3)
        coarse = cls(
            mesh, origin, spacing * coarse_factor, objects.signed_distance(mesh, cgrid).reshape(nc)
        )
        values = coarse(grid)
        near = np.abs(values) < band + np.sqrt(3.0) * spacing * coarse_factor
        values[near] = objects.signed_distance(mesh, grid[near])
        return cls(mesh, origin, spacing, values.reshape(n))

    def __call__(self, points) -> np.ndarray:
        """Signed distance (m, positive inside) at points (..., 3)."""
        p = np.asarray(points, dtype=float)
        shape = p.shape[:-1]
        p = np.ascontiguousarray(p.reshape(-1, 3))
        d = _trilinear(self.values, self.origin, 1.0 / self.spacing, p, np.empty(len(p)))
        return d.reshape(shape)

    def gradient(self, points, h: float | None = None) -> np.ndarray:
        """Central-difference gradient of the field (points inward), (..., 3)."""
        p = np.asarray(points, dtype=float)
        h = 0.5 * self.spacing if h is None else h
        g = np.empty(p.shape)
        for i in range(3):
            e = np.zeros(3)
            e[i] = h
            g[..., i] = (self(p + e) - self(p - e)) / (2 * h)
        return g

    def outward_normals(self, points) -> np.ndarray:
        """Unit outward normals (−∇φ/|∇φ|) at points (..., 3)."""
        g = -self.gradient(points)
        n = np.linalg.norm(g, axis=-1, keepdims=True)
        return g / np.maximum(n, 1e-12)

    def project(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Nearest surface points and outward normals for points near the surface (..., 3):
        ``p + φ(p) n(p)`` (one Newton step on the interpolated field)."""
        p = np.asarray(points, dtype=float)
        n = self.outward_normals(p)
        return p + self(p)[..., None] * n, n
