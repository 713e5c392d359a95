"""Meshcat drawing for vhdrake: contacts, meshes and GPIS estimates (thesis Table 3.4 colours).

Library code never starts Meshcat: callers pass a ``Meshcat`` (from ``StartMeshcat()`` in an
app). Everything is drawn under namespaced paths such as ``/vhdrake/gpis/mesh``.
"""

from __future__ import annotations

import numpy as np
import trimesh
from pydrake.common.value import AbstractValue
from pydrake.geometry import Box, Meshcat, Rgba
from pydrake.math import RigidTransform
from pydrake.systems.framework import Context, EventStatus, LeafSystem

from vhdrake.surface_estimate import GpisEstimate

# Table 3.4 colour code.
CONTACT_BLUE = Rgba(0.1, 0.3, 0.95, 1.0)
ESTIMATE_GREY = Rgba(0.6, 0.6, 0.6, 0.85)
OBJECT_YELLOW = Rgba(0.95, 0.8, 0.1, 0.35)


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


def variance_colors(variance: np.ndarray, vmax: float | None = None) -> np.ndarray:
    """Map variances to RGB (N, 3): green (certain) → red (uncertain)."""
    v = np.asarray(variance, dtype=np.float64)
    top = vmax if vmax is not None else max(float(np.max(v)) if v.size else 1.0, 1e-12)
    t = np.clip(v / top, 0.0, 1.0)[:, None]
    return (1.0 - t) * np.array([0.1, 0.8, 0.2]) + t * np.array([0.9, 0.1, 0.1])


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


class GpisMeshcatVisualizer(LeafSystem):
    """Draws the latest GPIS estimate in Meshcat whenever it changes.

    Input ports:
        estimate: ``GpisEstimate`` (W, m).
    Publishes every ``period`` s (no state; redraws only when the estimate object changed).
    """

    def __init__(
        self,
        meshcat: Meshcat,
        path: str = "/vhdrake/gpis",
        period: float = 0.05,
        X_WM: RigidTransform | None = None,
        color_by_variance: bool = True,
    ):
        super().__init__()
        self._meshcat, self._path, self._X = meshcat, path, X_WM
        self._color_by_variance = color_by_variance
        self._estimate_port = self.DeclareAbstractInputPort(
            "estimate", AbstractValue.Make(GpisEstimate())
        )
        self._drawn: list[int] = []  # id of the estimate on screen (a cache, not state)
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)
        self.DeclareForcedPublishEvent(self._publish)

    def estimate_input_port(self):
        return self._estimate_port

    def _publish(self, context: Context) -> EventStatus:
        estimate = self._estimate_port.Eval(context)
        if self._drawn and self._drawn[0] == id(estimate):
            return EventStatus.DidNothing()
        self._drawn[:] = [id(estimate)]
        draw_estimate(
            self._meshcat, f"{self._path}/mesh", estimate, self._color_by_variance, X_WM=self._X
        )
        if estimate.gpis is not None:
            pts, nrm = estimate.gpis.contact_points, estimate.gpis.contact_normals
            if len(nrm) != len(pts):  # fitted without normals: show the estimate's
                nrm = estimate.surface_normals(pts) if len(pts) else pts
            draw_contacts(self._meshcat, f"{self._path}/observations", pts, nrm, X_WM=self._X)
        return EventStatus.Succeeded()
