"""Footprint grasps: top grasps across an object resting on the support, the palm low (S4).

The surface and skeleton planners stop the open hand where it first touches the estimate,
which for a grasp from above is the open thumb's tip on the object's top (it stands 1.4 cm
out beyond the TCP): the fingers then curl in the air beside a low object. A footprint grasp
instead comes straight down across the object's **footprint** (its vertices projected on the
support plane) with the fingers (TCP x) along the footprint's minor axis and the TCP
``depth`` m below the local top, ``reach`` m beyond the grasp line towards the fingertips: the
open thumb comes down beside the near side, the closing fingers curl around the far side and
pull the object against the thumb and palm. Started at the pose, the station's simulated
ARMAR-6 lifts most low training objects this way; coming down onto it in the whole pipeline
it does not yet lift more objects than the other planners (docs/results/execution.md,
"Footprint grasps").

:func:`footprint_poses` gives the family's TCP poses for one mesh in **preference order**:
grasp lines through the footprint's centre first, then further along the major axis; for each,
the minor axis itself before the yawed variants; both finger directions (the arm reaches one
of them). Grasp lines whose local top stands higher than ``max_height`` are left out: the
family is for low objects. Poses in the mesh's frame (W when planning), lengths in m, angles in rad.

Public API: :class:`FootprintParams`, :func:`footprint_poses`, :func:`mesh_footprint_poses`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vhdrake import objects
from vhdrake.grasping.support import SupportPlane

SURFACE_SAMPLES = 2000  # area-weighted samples (fixed seed) beside a mesh's vertices


@dataclass(frozen=True, kw_only=True)
class FootprintParams:
    """The footprint family (m, deg)."""

    # Chosen on training objects (docs/results/execution.md, "Footprint grasps"): the best of
    # reach 0.04–0.10 m and depth 0.01–0.03 m executed on the station, then of min_height
    # 0.01–0.04 m with the hand descending onto the pose (the open thumb's tip stands 1.4 cm
    # beyond the TCP)
    reach: float = 0.08  # TCP beyond the grasp line along the fingers, m
    depth: float = 0.01  # TCP below the object's local top, m
    min_height: float = 0.03  # lowest TCP height above the support, m
    strip: float = 0.03  # half-width of the strip along the fingers whose top counts, m
    along: tuple[float, ...] = (0.0, -0.25, 0.25, -0.5, 0.5)  # grasp lines, × major half-extent
    yaws_deg: tuple[float, ...] = (0.0, -20.0, 20.0)  # finger directions about the minor axis
    # The hand's pre-shape (a key of PlannerParams.preshapes)
    preshape: str = "open"
    min_points: int = 8  # fewest surface points on or above the support to grasp on (≥ 3)
    # Tallest local top, m above the support: the fingers wrap only the top few cm of a
    # taller object, which a grasp from above does not hold
    max_height: float = 0.10

    def __post_init__(self):
        for name in ("reach", "depth", "min_height", "strip", "max_height"):
            v = getattr(self, name)
            if not np.isfinite(v) or (name in ("strip", "max_height") and v <= 0):
                raise ValueError(f"{name}: expected a finite length in m, got {v!r}")
        if isinstance(self.min_points, bool) or not isinstance(self.min_points, int):
            raise ValueError(f"min_points: expected an integer ≥ 3, got {self.min_points!r}")
        if self.min_points < 3:
            raise ValueError(f"min_points: expected an integer ≥ 3, got {self.min_points!r}")
        for name in ("along", "yaws_deg"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.ndim != 1 or len(v) == 0 or not np.all(np.isfinite(v)):
                raise ValueError(f"{name}: expected a non-empty tuple of numbers, got {v!r}")


def _plane_axes(normal: np.ndarray) -> np.ndarray:
    """Two unit vectors (2, 3) spanning the plane with ``normal``."""
    ref = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(normal, ref)
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(normal, e1)])


def footprint_poses(
    points, support: SupportPlane, params: FootprintParams | None = None
) -> np.ndarray:
    """TCP poses (N, 4, 4) of the footprint family on an object resting on ``support``, given
    by ``points`` (P, 3) on its surface (dense: vertices and samples of its mesh), both in one
    frame, in preference order (see the module docstring); (0, 4, 4) when fewer than
    ``params.min_points`` points lie on or above the support. The approach (TCP z) points into
    the support."""
    p = params or FootprintParams()
    V = np.asarray(points, dtype=float)
    if V.ndim != 2 or V.shape[1] != 3 or not np.all(np.isfinite(V)):
        raise ValueError(f"points: expected finite (P, 3) points, got shape {V.shape}")
    n = support.normal
    height = support.height(V)
    above = height >= -1e-6
    V, height = V[above], height[above]
    if len(V) < p.min_points:
        return np.zeros((0, 4, 4))
    E = _plane_axes(n)
    uv = V @ E.T  # footprint coordinates in the plane, m
    mean = uv.mean(axis=0)
    _, U = np.linalg.eigh(np.cov((uv - mean).T))
    minor2, major2 = U[:, 0], U[:, 1]
    s_major, s_minor = (uv - mean) @ major2, (uv - mean) @ minor2
    centre2 = (
        mean
        + major2 * 0.5 * (s_major.min() + s_major.max())
        + minor2 * 0.5 * (s_minor.min() + s_minor.max())
    )
    half_major = 0.5 * float(np.ptp(s_major))
    minor, major = minor2 @ E, major2 @ E  # in 3-D, in the plane
    poses = []
    for a in p.along:
        line2 = centre2 + a * half_major * major2
        for yaw in np.radians(p.yaws_deg):
            for sign in (1.0, -1.0):
                x = sign * (np.cos(yaw) * minor + np.sin(yaw) * major)
                x2 = x @ E.T
                across = np.abs((uv - line2) @ np.array([-x2[1], x2[0]]))
                in_strip = across <= p.strip
                if not np.any(in_strip):
                    continue
                top = float(height[in_strip].max())
                if top > p.max_height:
                    continue
                h = max(top - p.depth, p.min_height)
                origin = line2 @ E - support.offset * n + p.reach * x + h * n
                z = -n
                X = np.eye(4)
                X[:3, :3] = np.column_stack([x, np.cross(z, x), z])
                X[:3, 3] = origin
                poses.append(X)
    return np.array(poses).reshape(-1, 4, 4)


def mesh_footprint_poses(mesh, support: SupportPlane, params: FootprintParams | None = None):
    """:func:`footprint_poses` of a triangle mesh (``trimesh.Trimesh``, the support's frame):
    its vertices and :data:`SURFACE_SAMPLES` area-weighted surface samples drawn with a fixed
    seed, so the same mesh always gives the same poses."""
    samples, _ = objects.sample_surface(mesh, SURFACE_SAMPLES, np.random.default_rng(0))
    return footprint_poses(np.vstack([np.asarray(mesh.vertices), samples]), support, params)
