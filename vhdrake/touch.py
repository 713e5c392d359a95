"""Geometric touches: the fast stand-in for a physical touch, for data generation (§4.2, S2).

A spherical fingertip (radius ``radius``) moves from a start point along a unit direction until
it first touches the ground-truth surface; the contact is the surface point under the sphere
and its outward face normal. Queries are exact signed distances to the object mesh
(:func:`vhdrake.objects.signed_distance`), marched along the path with steps no longer than
the current clearance (sphere tracing) — so no touch is skipped through a thin part.
The planner that picks the touch never calls this module with ground truth in hand: only the
simulated "world" does.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform

from vhdrake import objects
from vhdrake.contact import Contact


def geometric_touch(
    obj,
    X_WO: RigidTransform,
    start_W,
    direction_W,
    max_travel: float,
    radius: float = 0.005,
    tolerance: float = 1e-4,
    time: float = 0.0,
) -> Contact | None:
    """First contact of a sphere moving from ``start_W`` along ``direction_W`` (W, m).

    Args:
        obj: the ground-truth :class:`~vhdrake.objects.ObjectModel` (or trimesh in its frame O).
        X_WO: object pose in W.
        start_W: sphere centre at the start (3,), m; must be clear of the object.
        direction_W: direction of motion (3,), normalised here.
        max_travel: give up after this path length, m (returns None: no contact).
        radius: fingertip sphere radius, m.
        tolerance: stop when the clearance is below this, m.
        time: timestamp for the returned contact, s.

    Returns the :class:`~vhdrake.contact.Contact` (surface point and outward normal in W,
    ``source="geometric"``) or None when nothing is touched within ``max_travel``.
    """
    p = np.asarray(start_W, dtype=np.float64).reshape(-1)
    d = np.asarray(direction_W, dtype=np.float64).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"start_W: expected 3 finite numbers, got {start_W!r}")
    if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) < 1e-12:
        raise ValueError(f"direction_W: expected a finite non-zero 3-vector, got {direction_W!r}")
    if not (np.isfinite(max_travel) and max_travel > 0):
        raise ValueError(f"max_travel: expected a positive length in m, got {max_travel!r}")
    d = d / np.linalg.norm(d)
    X_OW = X_WO.inverse()

    def clearance(point_W):  # distance from the sphere surface to the object, m
        return -float(objects.signed_distance(obj, X_OW.multiply(point_W)[None])[0]) - radius

    c = clearance(p)
    if c < 0:
        raise ValueError(f"start_W: the fingertip starts inside or touching the object ({c:.4f} m)")
    travelled = 0.0
    while c > tolerance:
        step = max(c, 0.5 * tolerance)
        if travelled + step > max_travel:
            return None
        travelled += step
        p = p + step * d
        c = clearance(p)
    closest, _, _, normal = objects.closest_points(obj, X_OW.multiply(p)[None])
    return Contact(
        p_W=X_WO.multiply(closest[0]),
        n_W=X_WO.rotation().multiply(normal[0]),
        time=time,
        source="geometric",
    )
