"""Geometric touches: the fast stand-in for a physical touch, for data generation (§4.2, S2).

The touching part — one spherical fingertip, or several spheres moving rigidly together (the
fingertips of an open hand) — moves from a start point along a unit direction until one of its
spheres first touches the ground-truth surface; the contact is the surface point under that
sphere and its outward face normal. Queries are exact signed distances to the object mesh
(:class:`vhdrake.objects.MeshDistance`), marched along the path with steps no longer than
the smallest clearance of the spheres (sphere tracing) — so no touch is skipped through a thin
part. The planner that picks the touch never calls this module with ground truth in hand:
only the simulated "world" does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform

from vhdrake import objects
from vhdrake.core.contact import Contact


@dataclass(frozen=True)
class SphereTouch:
    """A geometric touch: the contact, which sphere made it (index into the offsets) and the
    path length from the start, m."""

    contact: Contact
    sphere: int
    travel: float


def sweep_spheres(
    obj,
    X_WO: RigidTransform,
    start_W,
    direction_W,
    max_travel: float,
    radius=0.005,
    offsets_W=None,
    tolerance: float = 1e-4,
    time: float = 0.0,
) -> SphereTouch | None:
    """First contact of spheres moving rigidly from ``start_W`` along ``direction_W`` (W, m).

    Args:
        obj: the ground-truth :class:`~vhdrake.objects.ObjectModel` (or trimesh in its frame O).
        X_WO: object pose in W.
        start_W: the swept reference point at the start (3,), m.
        direction_W: direction of motion (3,), normalised here.
        max_travel: give up after this path length, m (returns None: no contact).
        radius: sphere radius, m: one for all spheres or one per sphere (K,).
        offsets_W: sphere centres relative to the reference point (K, 3), W, m (default: one
            sphere centred on it). All spheres must start clear of the object.
        tolerance: stop when the smallest clearance is below this, m.
        time: timestamp for the returned contact, s.

    Returns the :class:`SphereTouch` (the surface point under the touching sphere and its
    outward normal in W, ``source="geometric"``) or None when nothing is touched within
    ``max_travel``.
    """
    p = np.asarray(start_W, dtype=np.float64).reshape(-1)
    d = np.asarray(direction_W, dtype=np.float64).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"start_W: expected 3 finite numbers, got {start_W!r}")
    if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) < 1e-12:
        raise ValueError(f"direction_W: expected a finite non-zero 3-vector, got {direction_W!r}")
    if not (np.isfinite(max_travel) and max_travel > 0):
        raise ValueError(f"max_travel: expected a positive length in m, got {max_travel!r}")
    offsets = np.zeros((1, 3)) if offsets_W is None else np.asarray(offsets_W, dtype=np.float64)
    if offsets.ndim != 2 or offsets.shape[1] != 3 or len(offsets) == 0:
        raise ValueError(f"offsets_W: expected a (K, 3) array, got shape {offsets.shape}")
    if not np.all(np.isfinite(offsets)):
        raise ValueError("offsets_W: expected finite numbers")
    radii = np.asarray(radius, dtype=np.float64).reshape(-1)
    if len(radii) == 1:
        radii = np.full(len(offsets), radii[0])
    if radii.shape != (len(offsets),) or not np.all(np.isfinite(radii) & (radii >= 0)):
        raise ValueError(f"radius: expected one or {len(offsets)} lengths ≥ 0 in m, got {radius!r}")
    d = d / np.linalg.norm(d)
    X_OW = X_WO.inverse()
    distance = objects.MeshDistance(obj)  # the mesh's search trees, once per sweep

    def clearances(point_W):  # distance from each sphere's surface to the object (K,), m
        centres_O = X_OW.multiply((point_W + offsets).T).T
        return -distance(centres_O) - radii

    c = clearances(p)
    if c.min() < 0:
        k = int(np.argmin(c))
        raise ValueError(f"start_W: sphere {k} starts inside or touching the object ({c[k]:.4f} m)")
    travelled = 0.0
    while c.min() > tolerance:
        step = max(c.min(), 0.5 * tolerance)
        if travelled + step > max_travel:
            return None
        travelled += step
        p = p + step * d
        c = clearances(p)
    k = int(np.argmin(c))
    closest, _, _, normal = objects.closest_points(obj, X_OW.multiply(p + offsets[k])[None])
    contact = Contact(
        p_W=X_WO.multiply(closest[0]),
        n_W=X_WO.rotation().multiply(normal[0]),
        time=time,
        source="geometric",
    )
    return SphereTouch(contact, k, travelled)


def geometric_touch(
    obj,
    X_WO: RigidTransform,
    start_W,
    direction_W,
    max_travel: float,
    radius=0.005,
    tolerance: float = 1e-4,
    time: float = 0.0,
    offsets_W=None,
) -> Contact | None:
    """The contact of :func:`sweep_spheres` (same arguments), or None: by default one
    spherical fingertip of ``radius`` (m) centred on ``start_W`` at the start."""
    touch = sweep_spheres(
        obj, X_WO, start_W, direction_W, max_travel, radius, offsets_W, tolerance, time
    )
    return None if touch is None else touch.contact


def swept_centres(start_W, direction_W, travel: float, spacing: float = 0.01) -> np.ndarray:
    """Centres (M, 3) of a sphere swept from ``start_W`` along ``direction_W`` (normalised
    here) for ``travel`` m, every ``spacing`` m or closer, both ends included (W, m). Where the
    sweep touched nothing, each lies at least the sphere's radius outside the object."""
    p = np.asarray(start_W, dtype=np.float64).reshape(3)
    d = np.asarray(direction_W, dtype=np.float64).reshape(3)
    if not (np.all(np.isfinite(d)) and np.linalg.norm(d) > 1e-12):
        raise ValueError(f"direction_W: expected a finite non-zero 3-vector, got {direction_W!r}")
    if not (np.isfinite(travel) and travel >= 0):
        raise ValueError(f"travel: expected a length ≥ 0 in m, got {travel!r}")
    if not (np.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing: expected a positive length in m, got {spacing!r}")
    s = np.linspace(0.0, travel, int(np.ceil(travel / spacing)) + 1)
    return p + s[:, None] * (d / np.linalg.norm(d))
