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
from pydrake.perception import BaseField, Fields, PointCloud
from pydrake.systems.framework import Context, EventStatus, LeafSystem

from vhdrake.surface.estimate import GpisEstimate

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


# ----------------------------------------------------------------- exploration (thesis §3.6.1)
def rating_colors(ratings: np.ndarray) -> np.ndarray:
    """Map ratings to RGB (N, 3), Table 3.4: red (low) → green (high), scaled to their range."""
    r = np.asarray(ratings, dtype=np.float64).reshape(-1)
    if r.size == 0:
        return np.empty((0, 3))
    lo, hi = float(np.min(r)), float(np.max(r))
    t = (r - lo) / (hi - lo) if hi > lo else np.ones_like(r)
    return (1.0 - t)[:, None] * np.array([0.9, 0.1, 0.1]) + t[:, None] * np.array([0.1, 0.8, 0.2])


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


class ExplorationMeshcatVisualizer(LeafSystem):
    """Draws a tactile exploration: fingertip, travelled path, contacts, rated candidates.

    Input ports:
        X_WF: ``RigidTransform``, the fingertip pose.
        contacts: ``list[Contact]`` (W).
        status: ``PlannerStatus`` of the ExplorationPlanner (candidates and ratings, current
            trajectory).
    Publishes every ``period`` s; the travelled path is a drawing cache (not state), cleared
    when time goes backwards (a new run).
    """

    def __init__(
        self,
        meshcat: Meshcat,
        path: str = "/vhdrake/exploration",
        period: float = 0.05,
        fingertip_radius: float = 0.005,
    ):
        super().__init__()
        from pydrake.geometry import Sphere

        from vhdrake.systems.planners.exploration_planner import PlannerStatus

        self._meshcat, self._path = meshcat, path
        self._pose_port = self.DeclareAbstractInputPort(
            "X_WF", AbstractValue.Make(RigidTransform())
        )
        self._contacts_port = self.DeclareAbstractInputPort("contacts", AbstractValue.Make([]))
        self._status_port = self.DeclareAbstractInputPort(
            "status", AbstractValue.Make(PlannerStatus())
        )
        meshcat.SetObject(f"{path}/fingertip", Sphere(fingertip_radius), CONTACT_BLUE)
        self._cache = {"path": [], "t": -1.0, "n": -1, "status": None}
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)
        self.DeclareForcedPublishEvent(self._publish)

    def X_WF_input_port(self):
        return self._pose_port

    def contacts_input_port(self):
        return self._contacts_port

    def status_input_port(self):
        return self._status_port

    def _publish(self, context: Context) -> EventStatus:
        cache, t = self._cache, context.get_time()
        if t < cache["t"]:
            cache.update(path=[], n=-1, status=None)
        cache["t"] = t
        X = self._pose_port.Eval(context)
        self._meshcat.SetTransform(f"{self._path}/fingertip", X)
        cache["path"].append(np.array(X.translation()))
        draw_polyline(self._meshcat, f"{self._path}/path", np.array(cache["path"]))
        contacts = self._contacts_port.Eval(context)
        if len(contacts) != cache["n"]:
            cache["n"] = len(contacts)
            pts = np.array([c.p_W for c in contacts]).reshape(-1, 3)
            nrm = np.array([c.n_W for c in contacts]).reshape(-1, 3)
            draw_contacts(self._meshcat, f"{self._path}/contacts", pts, nrm)
        status = self._status_port.Eval(context)
        if status.trajectory is not None and cache["status"] is not status.trajectory:
            cache["status"] = status.trajectory
            draw_candidates(
                self._meshcat, f"{self._path}/candidates", status.candidates, status.ratings
            )
            curve = status.trajectory.position(np.linspace(0.0, 1.0, 40))
            draw_polyline(self._meshcat, f"{self._path}/plan", curve, Rgba(0.1, 0.3, 0.95, 0.4), 1)
        return EventStatus.Succeeded()


def add_exploration_visualization(
    builder,
    meshcat: Meshcat,
    obj,
    X_WO,
    kinematics,
    sensor,
    estimator,
    planner,
    fingertip_radius: float = 0.005,
):
    """Wire Table 3.4 drawing into an exploration diagram: object (yellow), GPIS (grey),
    contacts/path (blue), candidate ratings (red → green). Returns the visualizer."""
    draw_mesh(meshcat, "/vhdrake/object", obj.mesh, OBJECT_YELLOW, X_WM=X_WO)
    gpis_viz = builder.AddSystem(
        GpisMeshcatVisualizer(meshcat, "/vhdrake/gpis", period=0.1, color_by_variance=False)
    )
    gpis_viz.set_name("meshcat_gpis")
    builder.Connect(estimator.estimate_output_port(), gpis_viz.estimate_input_port())
    viz = builder.AddSystem(
        ExplorationMeshcatVisualizer(meshcat, fingertip_radius=fingertip_radius)
    )
    viz.set_name("meshcat_exploration")
    builder.Connect(kinematics.X_WF_output_port(), viz.X_WF_input_port())
    builder.Connect(sensor.contacts_output_port(), viz.contacts_input_port())
    builder.Connect(planner.status_output_port(), viz.status_input_port())
    return viz


def serve_until_interrupted() -> None:
    """Keep an app's Meshcat server alive until Ctrl-C (apps call this after their run)."""
    import time

    print("Serving Meshcat; press Ctrl-C to quit.", flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
