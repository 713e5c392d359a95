"""Benchmark scenes for grasp planning: an object on the table, what S1 saw and what S2 touched.

* :func:`sense_scene` — the real stages: the station's head camera renders the object and the
  S1 extractor returns ~100 points with normals (:func:`look_at`); S2 touches its unseen back
  with the shared next-best-touch planner, executed geometrically against the ground truth
  (:func:`vhdrake.exploration.visuo_haptic.explore_geometric`).

Geometric stand-ins (no rendering, no robot; fast, for tests and quick looks):

* :func:`visible_points` — "camera" points: surface samples of the ground-truth mesh that face
  a camera position and are not occluded (ray cast with trimesh), sub-sampled to about
  ``n_points`` (the thesis reduces the cloud to ~100 points, §4.2.3), with optional Gaussian
  noise. Normals are the true face normals (the S1 extractor estimates them; we skip that).
* :func:`back_touch` — one tactile contact on the unseen back: the first hit of a horizontal ray
  shot from behind the object (away from the camera) at the visual points' centroid. This
  stands in for one next-best touch (§4.2.2), whose target also lies on the unseen back.

Everything is in the world frame W, metres.

Scene priors (not in the thesis; the chosen set of ``apps/bench_fusion.py --priors``):
:func:`prior_gpis` — the support plane and its contacts, thin-plate R ≥ 0.3 m — and
:func:`free_space_evidence` — the camera's free space as outside evidence.

Public API: :class:`Scene`, :func:`sense_scene`, :func:`look_at`, :func:`make_scene`,
:func:`visible_points`, :func:`back_touch`, :func:`prior_gpis`, :func:`free_space_evidence`,
:data:`SENSING_JOINTS`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import trimesh

from vhdrake import objects
from vhdrake.core.contact import contacts_to_arrays
from vhdrake.exploration.visuo_haptic import explore_geometric
from vhdrake.perception.free_space import object_free_evidence
from vhdrake.station.scenario import Scenario
from vhdrake.station.wiring import LookAtObject
from vhdrake.surface.estimate import GpisParams

DEFAULT_CAMERA = np.array([0.05, -0.1, 1.55])  # m, W: about where ARMAR-6's head camera sits
TABLE_HEIGHT = 0.85  # m
OBJECT_XY = (0.55, -0.25)  # m, W: the table spot in front of the right hand
# m, W: where the benchmarks let the station's camera see objects: clear of the right hand,
# which hangs above OBJECT_XY in its nominal posture (S1 filters the robot out of the depth
# image, but the hand would still hide part of the object).
SENSING_XY = (0.6, -0.15)
# The head pose S1 looks from (over the nominal posture): the torso 0.2 m higher. In the
# nominal posture (torso at −0.3 m) the camera sits 0.37 m above the table and 0.3 m behind
# SENSING_XY, so the top of an object taller than ~0.15 m is nearer than the camera's 0.35 m
# minimum depth and above the image (a 0.24 m pitcher lost its top 9 cm). At −0.1 m it is
# 0.45 m away and inside the image up to ~0.3 m tall objects (training camera-only mean with
# the priors, 13 objects: 7.6 → 5.9 mm; −0.2 / 0.0 m: 6.0 / 5.9 mm). The arm keeps its joint
# posture, so the hand rises with the torso, out of the line of sight.
SENSING_JOINTS = {"TorsoJoint": -0.1}
# Thin-plate R lower bound with the priors, m: with R = 0.1 m the free-space and support
# observations grow sheets off round objects (training camera-only mean 9.0 → 7.1 mm).
PRIORS_RADIUS_MIN = 0.3


def prior_gpis(
    params: GpisParams | None = None,
    table_z: float | None = None,
    radius_min: float = PRIORS_RADIUS_MIN,
) -> GpisParams:
    """``params`` (default ``GpisParams()``) with the scene priors: contacts on the support
    plane under the seen footprint (``support_contacts``), thin-plate R ≥ ``radius_min`` (m)
    and, given ``table_z`` (W, m), the estimate cut at the table (``support_z``; None keeps
    ``params.support_z``). The free space comes separately (:func:`free_space_evidence`)."""
    params = GpisParams() if params is None else params
    over = dict(support_contacts=True, radius_min=float(radius_min))
    if table_z is not None:
        over["support_z"] = float(table_z)
    return replace(params, **over)


def free_space_evidence(
    view,
    points,
    table_z: float | None,
    stride: int = 2,
    voxel: float = 0.015,
    scale: float = 1.0,
    ball: bool = False,
    cap: float | None = None,
) -> dict:
    """Keyword arguments of ``estimate_surface`` / ``explore_geometric`` with the camera's free
    space near ``points`` (N, 3; W, m): ``free_points``, ``free_distances`` (m, at most
    ``cap``) from :func:`~vhdrake.perception.free_space.object_free_evidence` of ``view`` (a
    ``DepthView``) above ``table_z``; ``{}`` when ``view`` is None (no depth image)."""
    if view is None:
        return {}
    fp, fd = object_free_evidence(
        view, points, table_z, stride=stride, voxel=voxel, scale=scale, ball=ball
    )
    if cap is not None:
        fd = np.minimum(fd, cap)
    return dict(free_points=fp, free_distances=fd)


@dataclass(frozen=True)
class Scene:
    """One benchmark scene: ground truth, visual points and touches (W, m)."""

    name: str
    object_model: objects.ObjectModel
    X_WO: np.ndarray  # (4, 4) object pose
    mesh_W: trimesh.Trimesh  # ground-truth mesh in W
    visual_points: np.ndarray  # (N, 3)
    visual_normals: np.ndarray  # (N, 3) outward
    contact_points: np.ndarray  # (k, 3)
    contact_normals: np.ndarray  # (k, 3) outward
    # The camera's depth image (vhdrake.perception.free_space.DepthView: free-space evidence),
    # or None for the geometric stand-ins.
    view: object | None = None
    table_z: float | None = None  # m, the table top the object rests on (None: unknown)


def visible_points(
    mesh_W: trimesh.Trimesh,
    camera,
    n_points: int = 100,
    rng=None,
    noise: float = 0.0,
    n_candidates: int = 20000,
    min_height: float | None = None,
    pixel: float = 0.004,
) -> tuple[np.ndarray, np.ndarray]:
    """Points (≤ n_points, 3) and outward normals of ``mesh_W`` seen from ``camera`` (W, m).

    Visibility by a z-buffer: dense surface samples are projected onto the image sphere of
    the camera in bins of ``pixel`` rad; a sample is seen if it faces the camera and lies
    within 3 mm of the nearest sample of its bin. ``min_height``: drop points below this z
    (the table hides the bottom). Raises ValueError when nothing is visible."""
    rng = np.random.default_rng(rng)
    cam = np.asarray(camera, dtype=float).reshape(3)
    if not np.all(np.isfinite(cam)):
        raise ValueError(f"camera: expected a finite position in m, got {camera!r}")
    p, n = objects.sample_surface(mesh_W, n_candidates, rng)
    view = p - cam
    dist = np.linalg.norm(view, axis=1)
    d = view / dist[:, None]
    # Image coordinates: angles about the mean viewing direction.
    z = d.mean(axis=0)
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x = x / np.linalg.norm(x) if np.linalg.norm(x) > 1e-9 else np.array([1.0, 0, 0])
    y = np.cross(z, x)
    u = np.floor(np.arctan2(d @ x, d @ z) / pixel).astype(np.int64)
    v = np.floor(np.arctan2(d @ y, d @ z) / pixel).astype(np.int64)
    key = (u - u.min()) * (v.max() - v.min() + 1) + (v - v.min())
    nearest = np.full(key.max() + 1, np.inf)
    np.minimum.at(nearest, key, dist)
    seen = (dist <= nearest[key] + 0.003) & (np.sum(d * n, axis=1) < -0.05)
    if min_height is not None:
        seen &= p[:, 2] > min_height
    idx = np.flatnonzero(seen)
    if len(idx) == 0:
        raise ValueError("camera: no surface point of the mesh is visible from it")
    if len(idx) > n_points:
        idx = rng.choice(idx, n_points, replace=False)
    pts = p[idx] + (rng.normal(0.0, noise, (len(idx), 3)) if noise > 0 else 0.0)
    return pts, n[idx]


def back_touch(
    mesh_W: trimesh.Trimesh, camera, visual_points, rng=None, spread: float = 0.3
) -> tuple[np.ndarray, np.ndarray]:
    """One contact (1, 3) with outward normal (1, 3) on the side facing away from ``camera``:
    where a horizontal ray from behind, aimed at the visual centroid with its direction turned
    by a random yaw in ±``spread`` rad, meets the surface (the outermost surface sample within
    5 mm of the ray)."""
    rng = np.random.default_rng(rng)
    c = np.asarray(visual_points, dtype=float).reshape(-1, 3).mean(axis=0)
    away = c - np.asarray(camera, dtype=float)
    away[2] = 0.0
    if np.linalg.norm(away) < 1e-9:
        away = np.array([1.0, 0.0, 0.0])
    yaw = rng.uniform(-spread, spread)
    cy, sy = np.cos(yaw), np.sin(yaw)
    u = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1.0]]) @ (away / np.linalg.norm(away))
    p, n = objects.sample_surface(mesh_W, 20000, rng)
    rel = p - c
    along = rel @ u
    off = np.linalg.norm(rel - along[:, None] * u, axis=1)
    near = np.flatnonzero((off < 0.005) & (np.sum(n * u, axis=1) > 0))
    if len(near) == 0:
        raise ValueError("back_touch: the ray from behind missed the object")
    i = near[np.argmax(along[near])]
    return p[i : i + 1], n[i : i + 1]


def make_scene(
    name: str,
    yaw: float,
    rng=None,
    n_visual: int = 100,
    n_touches: int = 1,
    noise: float = 0.001,
    camera=DEFAULT_CAMERA,
    **load_kwargs,
) -> Scene:
    """The object ``name`` resting on the table at ``OBJECT_XY`` rotated by ``yaw`` (rad),
    seen from ``camera`` and touched ``n_touches`` times from behind."""
    rng = np.random.default_rng(rng)
    obj = objects.load(name, collision="convex_hull", **load_kwargs)
    X_WO = objects.resting_pose(obj, *OBJECT_XY, TABLE_HEIGHT, yaw).GetAsMatrix4()
    mesh_W = obj.mesh.copy()
    mesh_W.apply_transform(X_WO)
    vp, vn = visible_points(mesh_W, camera, n_visual, rng, noise, min_height=TABLE_HEIGHT + 0.003)
    cps, cns = [], []
    for _ in range(n_touches):
        cp, cn = back_touch(mesh_W, camera, vp, rng)
        cps.append(cp)
        cns.append(cn)
    cp = np.vstack(cps) if cps else np.zeros((0, 3))
    cn = np.vstack(cns) if cns else np.zeros((0, 3))
    return Scene(name, obj, X_WO, mesh_W, vp, vn, cp, cn, table_z=TABLE_HEIGHT)


def look_at(
    name: str,
    xy=SENSING_XY,
    yaw_deg: float = 0.0,
    perception=None,
    joint_positions=None,
    scale: float = 1.0,
    params: dict | None = None,
):
    """S1 on the station: the object ``name`` (scaled by ``scale``; ``params``: a
    primitive's dimensions, name → value or list, m) rests on the table at ``xy`` (W, m)
    turned by ``yaw_deg``; the head camera renders it and the extractor segments it
    (``perception``: a :class:`~vhdrake.perception.object_cloud.PerceptionParams`, default ~100
    points). Returns
    ``(ObjectCloud, X_WO, table top z)``; the cloud's ``status`` says whether anything was
    seen, its ``view`` is the depth image (:class:`~vhdrake.perception.free_space.DepthView`:
    intrinsics and the camera's pose X_WC, the sensor frame). ``joint_positions``: joint name →
    position (rad or m) over the nominal posture while looking (default
    :data:`SENSING_JOINTS`, the torso raised; ``{}``: the nominal posture)."""
    base = Scenario()
    joints = SENSING_JOINTS if joint_positions is None else joint_positions
    scenario = replace(
        base,
        object=replace(
            base.object,
            name=name,
            scale=float(scale),
            params={k: list(np.atleast_1d(v)) for k, v in (params or {}).items()},
            collision="convex_hull",
            resting=True,
            xy=[float(xy[0]), float(xy[1])],
            yaw_deg=float(yaw_deg),
        ),
        camera=replace(base.camera, enabled=True),
    )
    if joints:
        scenario = replace(scenario, robot=replace(base.robot, joint_positions=dict(joints)))
    cloud, _, X_WO = LookAtObject(scenario, perception)
    return cloud, X_WO, scenario.table.top_height


def sense_scene(
    name: str,
    yaw: float,
    rng=None,
    n_touches: int = 1,
    touch_params=None,
    gpis=None,
    xy=SENSING_XY,
    priors: bool = False,
) -> Scene:
    """S1 + S2 for one scene: ``name`` at ``xy`` turned by ``yaw`` (rad), seen by the station's
    camera (:func:`look_at`) and touched ``n_touches`` times by the shared planner
    (:class:`vhdrake.exploration.visuo_haptic.TouchPlanParams`, default IGEF) against the
    ground truth. ``priors``: S2's GPIS uses the scene priors (:func:`prior_gpis` of ``gpis``
    at the table, the camera's free space near the visual points), as
    ``apps/bench_fusion.py --priors`` does. Raises ValueError when S1 sees nothing."""
    rng = np.random.default_rng(rng)
    cloud, X_WO, table_z = look_at(name, xy, np.degrees(yaw))
    if cloud.status != "ok":
        raise ValueError(f"{name}: the head camera saw no object ({cloud.status})")
    obj = objects.load(name, collision="convex_hull")
    free = {}
    if priors:
        gpis = prior_gpis(gpis, table_z)
        free = free_space_evidence(cloud.view, cloud.points, table_z)
    s2 = explore_geometric(
        obj,
        X_WO,
        cloud.points,
        cloud.normals,
        n_touches,
        gpis or GpisParams(),
        touch_params,
        support_z=table_z,
        viewpoint=cloud.viewpoint,
        rng=rng,
        **free,
    )
    cp, cn = contacts_to_arrays(s2.contacts)
    X = X_WO.GetAsMatrix4()
    mesh_W = obj.mesh.copy()
    mesh_W.apply_transform(X)
    return Scene(
        name, obj, X, mesh_W, cloud.points, cloud.normals, cp, cn, view=cloud.view, table_z=table_z
    )
