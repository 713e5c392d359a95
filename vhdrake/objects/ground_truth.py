"""Ground-truth queries on an object's surface for benchmarks (vectorised, libigl).

All in the object frame O, metres: :func:`sample_surface` (area-weighted points with outward
face normals), :func:`signed_distance` (**positive inside**, negative outside — the GPIS
convention of thesis eq 3.5, ``f > 0`` inside) and :func:`closest_points`. Distances are exact
(~10 µs per point for YCB meshes).
"""

import numpy as np
import trimesh

from vhdrake.objects.model import ObjectModel


def _mesh_of(obj) -> trimesh.Trimesh:
    if isinstance(obj, ObjectModel):
        return obj.mesh
    if isinstance(obj, trimesh.Trimesh):
        return obj
    raise ValueError(f"obj: expected an ObjectModel or trimesh.Trimesh, got {type(obj).__name__}")


def _query_points(points) -> np.ndarray:
    P = np.asarray(points, dtype=float)
    if P.ndim == 1 and P.shape[0] == 3:
        P = P[None, :]
    if P.ndim != 2 or P.shape[1] != 3 or not np.all(np.isfinite(P)):
        raise ValueError(f"points: expected a finite (N, 3) array in metres, got shape {P.shape}")
    return np.ascontiguousarray(P)


def sample_surface(obj, n: int, rng) -> tuple[np.ndarray, np.ndarray]:
    """Area-weighted uniform surface samples: ``(points (n, 3), outward unit normals (n, 3))``.

    Points in the object frame (m); normals are the normals of the sampled faces. ``rng``: a
    ``numpy.random.Generator`` or an integer seed.
    """
    mesh = _mesh_of(obj)
    if not isinstance(n, int | np.integer) or n < 0:
        raise ValueError(f"n: expected a number of samples ≥ 0, got {n!r}")
    if isinstance(rng, int | np.integer):
        rng = np.random.default_rng(int(rng))
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng: expected a numpy.random.Generator or an int seed, got {rng!r}")
    area = mesh.area_faces
    cdf = np.cumsum(area)
    faces = np.searchsorted(cdf, rng.random(n) * cdf[-1], side="right")
    faces = np.minimum(faces, len(area) - 1)
    uv = rng.random((n, 2))
    flip = uv.sum(axis=1) > 1.0
    uv[flip] = 1.0 - uv[flip]
    tri = mesh.triangles[faces]
    points = tri[:, 0] + uv[:, :1] * (tri[:, 1] - tri[:, 0]) + uv[:, 1:] * (tri[:, 2] - tri[:, 0])
    return points, np.array(mesh.face_normals[faces])


def signed_distance(obj, points) -> np.ndarray:
    """Signed distance (m) of ``points`` (N, 3) to the surface: **positive inside**, negative
    outside (GPIS convention, thesis eq 3.5). Exact distance to the triangles; the sign comes
    from the angle-weighted pseudo-normal for watertight meshes and, for open ones (a GPIS
    mesh cut by its grid), from the fast winding number (Barill et al. 2018) thresholded at ½.
    (libigl's winding-number signed distance returns (1 − 2w)·d, which is not a distance
    where w is not 0 or 1, i.e. near the holes of an open mesh.)"""
    import igl

    mesh = _mesh_of(obj)
    P = _query_points(points)
    V = np.asarray(mesh.vertices, dtype=float)
    F = np.asarray(mesh.faces, dtype=np.int64)
    if mesh.is_watertight:
        s, _, _, _ = igl.signed_distance(P, V, F, sign_type=igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL)
        return -s  # libigl is negative inside
    return MeshDistance(mesh)(P)


class MeshDistance:
    """Signed distances (m, positive inside) to one mesh with its search trees built once, for
    many small queries (sphere tracing): the exact distance to the triangles (an AABB tree),
    signed by the fast winding number (w > ½). On watertight meshes it equals
    :func:`signed_distance` (whose pseudo-normal sign can differ only on the surface)."""

    def __init__(self, obj):
        import igl

        mesh = _mesh_of(obj)
        self._V = np.ascontiguousarray(mesh.vertices, dtype=float)
        self._F = np.ascontiguousarray(mesh.faces, dtype=np.int64)
        self._tree = igl.AABB()
        self._tree.init(self._V, self._F)
        self._winding = igl.FastWindingNumberBVH()
        self._winding.init(self._V, self._F, 2)

    def __call__(self, points) -> np.ndarray:
        P = _query_points(points)
        d = np.sqrt(self._tree.squared_distance(self._V, self._F, P)[0])
        return np.where(self._winding.winding_number(P) > 0.5, d, -d)


def closest_points(obj, points) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Closest surface points: ``(closest (N, 3), distance ≥ 0 (N,), face index (N,),
    outward face normal (N, 3))``, object frame, metres."""
    import igl

    mesh = _mesh_of(obj)
    P = _query_points(points)
    d, faces, closest, _ = igl.signed_distance(
        P,
        np.asarray(mesh.vertices, dtype=float),
        np.asarray(mesh.faces, dtype=np.int64),
        sign_type=igl.SIGNED_DISTANCE_TYPE_UNSIGNED,
    )
    return closest, np.abs(d), faces, np.array(mesh.face_normals[faces])
