"""Meshcat drawing of contacts, meshes, points and GPIS estimates (thesis Table 3.4 colours).

Library code never starts Meshcat: callers pass a ``Meshcat`` (from ``start_meshcat()`` in an
app). Everything is drawn under namespaced paths such as ``/vhdrake/gpis/mesh``.
"""

from __future__ import annotations

import numpy as np
import trimesh
from pydrake.geometry import Box, Meshcat, Rgba
from pydrake.math import RigidTransform
from pydrake.perception import BaseField, Fields, PointCloud

from vhdrake.surface.estimate import GpisEstimate
from vhdrake.visualization.colors import (
    CONTACT_BLUE,
    ESTIMATE_GREY,
    rating_colors,
    variance_colors,
)


def _f3(a: np.ndarray) -> np.ndarray:
    return np.asfortranarray(np.asarray(a, dtype=np.float64).T)


def draw_mesh(
    meshcat: Meshcat,
    path: str,
    mesh: trimesh.Trimesh,
    rgba: Rgba = ESTIMATE_GREY,
    vertex_colors: np.ndarray | None = None,
    X_WM: RigidTransform | None = None,
) -> None:
    """Draw a triangle mesh (vertices in frame M, m) with one colour or per-vertex RGB (N, 3)."""
    verts = _f3(mesh.vertices)
    faces = np.asfortranarray(np.asarray(mesh.faces, dtype=np.int32).T)
    if vertex_colors is None:
        meshcat.SetTriangleMesh(path, verts, faces, rgba)
    else:
        meshcat.SetTriangleColorMesh(path, verts, faces, _f3(vertex_colors))
    meshcat.SetTransform(path, X_WM or RigidTransform())


def draw_contacts(
    meshcat: Meshcat,
    path: str,
    points: np.ndarray,
    normals: np.ndarray,
    size: float = 0.004,
    normal_length: float = 0.02,
    rgba: Rgba = CONTACT_BLUE,
    X_WM: RigidTransform | None = None,
) -> None:
    """Contacts as small boxes with normal lines (Table 3.4: blue), positions in frame M."""
    meshcat.Delete(path)
    X = X_WM or RigidTransform()
    points, normals = np.asarray(points).reshape(-1, 3), np.asarray(normals).reshape(-1, 3)
    for i, p in enumerate(points):
        meshcat.SetObject(f"{path}/box_{i}", Box(size, size, size), rgba)
        meshcat.SetTransform(f"{path}/box_{i}", X @ RigidTransform(p))
    if len(points):
        start = X.multiply(points.T)
        end = X.multiply((points + normal_length * normals).T)
        meshcat.SetLineSegments(f"{path}/normals", start, end, 2.0, rgba)


def draw_estimate(
    meshcat: Meshcat,
    path: str,
    estimate: GpisEstimate,
    color_by_variance: bool = True,
    vmax: float | None = None,
    X_WM: RigidTransform | None = None,
) -> None:
    """Draw a GPIS estimate's mesh (grey, or coloured by posterior variance) at ``path``."""
    if estimate.mesh is None:
        meshcat.Delete(path)
        return
    colors = None
    if color_by_variance and (
        estimate.variance_gpis is not None or estimate.params.kernel == "squared_exponential"
    ):
        colors = variance_colors(estimate.variance(estimate.mesh.vertices), vmax)
    draw_mesh(meshcat, path, estimate.mesh, ESTIMATE_GREY, colors, X_WM)


def draw_points(
    meshcat: Meshcat, path: str, points: np.ndarray, colors, size: float = 0.002
) -> None:
    """Points (N, 3) in W as small squares; ``colors`` RGB in [0, 1], one (3,) or per point."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    meshcat.Delete(path)
    if len(points) == 0:
        return
    rgb = np.broadcast_to(np.asarray(colors, dtype=np.float64), points.shape)
    cloud = PointCloud(len(points), Fields(BaseField.kXYZs | BaseField.kRGBs))
    cloud.mutable_xyzs()[:] = points.T
    cloud.mutable_rgbs()[:] = np.clip(255 * rgb, 0, 255).astype(np.uint8).T
    meshcat.SetObject(path, cloud, size)


def draw_candidates(
    meshcat: Meshcat, path: str, points: np.ndarray, ratings: np.ndarray, size: float = 0.002
) -> None:
    """Rated exploration candidates (W) as a point cloud of small squares, red → green."""
    draw_points(meshcat, path, points, rating_colors(ratings), size)


def draw_polyline(
    meshcat: Meshcat, path: str, points: np.ndarray, rgba: Rgba = CONTACT_BLUE, width: float = 2
) -> None:
    """A curve through points (N, 3) in W (Table 3.4: the exploration trajectory in blue)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) < 2:
        meshcat.Delete(path)
        return
    meshcat.SetLine(path, _f3(points), width, rgba)
