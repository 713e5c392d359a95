"""Scene priors for the surface estimate, beyond the thesis's GPIS (W, m; normals outward).

* :func:`voxel_average` — a dense visual cloud averaged on a voxel grid to at most a given
  number of points (``GpisParams.method = "voxel"``).
* :func:`support_prior` — the object rests on a horizontal support at ``GpisParams.support_z``:
  contacts on the plane under the seen footprint (``support_contacts``) and outside evidence
  below the plane (``support_free``).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError


def voxel_average(points, normals, max_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Points (≤ max_points, 3) and unit normals averaged per voxel; the voxel edge grows by
    10 % steps from the cloud's mean spacing until at most ``max_points`` voxels are occupied."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    if len(p) <= max_points:
        return p, n
    extent = float(np.max(p.max(axis=0) - p.min(axis=0)))
    voxel = max(extent / np.sqrt(max_points), 1e-4)
    while True:
        key = np.floor((p - p.min(axis=0)) / voxel).astype(np.int64)
        _, inverse, count = np.unique(key, axis=0, return_inverse=True, return_counts=True)
        if len(count) <= max_points:
            break
        voxel *= 1.1
    inverse = inverse.reshape(-1)
    out_p = np.zeros((len(count), 3))
    out_n = np.zeros((len(count), 3))
    np.add.at(out_p, inverse, p)
    np.add.at(out_n, inverse, n)
    out_p /= count[:, None]
    length = np.linalg.norm(out_n, axis=1)
    ok = length > 1e-6  # normals that cancel carry no direction: drop the voxel
    return out_p[ok], out_n[ok] / length[ok, None]


def _footprint_grid(xy: np.ndarray, spacing: float, inset: float) -> np.ndarray:
    """Grid points (K, 2) at ``spacing`` inside the convex hull of ``xy`` shrunk by ``inset``."""
    try:
        hull = ConvexHull(xy)
    except (QhullError, ValueError):
        return np.empty((0, 2))
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    gx, gy = np.meshgrid(
        np.arange(lo[0], hi[0] + 1e-9, spacing), np.arange(lo[1], hi[1] + 1e-9, spacing)
    )
    g = np.column_stack([gx.ravel(), gy.ravel()])
    eq = hull.equations  # n·x + b ≤ 0 inside, |n| = 1
    inside = np.all(g @ eq[:, :2].T + eq[:, 2] <= -inset, axis=1)
    return g[inside]


def support_prior(visual_points, contact_points, params):
    """The support prior's observations for ``params`` (a GpisParams).

    Returns ``(points (K, 3), outward normals (K, 3), free points (L, 3), free distances (L,))``
    — contacts on the plane ``z = support_z`` under the visual points' footprint (normal −z)
    when ``support_contacts``, and points 1 and 3 cm below the plane under the padded footprint
    of all observations, that far outside, when ``support_free``. Empty without ``support_z``.
    """
    empty = (np.empty((0, 3)), np.empty((0, 3)), np.empty((0, 3)), np.empty(0))
    z = params.support_z
    if z is None or not (params.support_contacts or params.support_free):
        return empty
    vp = np.asarray(visual_points, dtype=np.float64).reshape(-1, 3)
    cp = np.asarray(contact_points, dtype=np.float64).reshape(-1, 3)
    sp, sn, fp, fd = empty
    low = vp
    if params.support_footprint_height is not None:
        low = vp[vp[:, 2] <= z + params.support_footprint_height]
    if params.support_contacts and len(low) >= 3:
        g = _footprint_grid(low[:, :2], params.support_spacing, params.support_inset)
        sp = np.column_stack([g, np.full(len(g), z)])
        sn = np.tile([0.0, 0.0, -1.0], (len(g), 1))
    if params.support_free:
        allp = np.vstack([vp, cp])
        lo, hi = allp[:, :2].min(axis=0) - 0.03, allp[:, :2].max(axis=0) + 0.03
        step = 2.0 * params.support_spacing
        gx, gy = np.meshgrid(
            np.arange(lo[0], hi[0] + 1e-9, step), np.arange(lo[1], hi[1] + 1e-9, step)
        )
        g = np.column_stack([gx.ravel(), gy.ravel()])
        depths = (0.01, 0.03)
        fp = np.vstack([np.column_stack([g, np.full(len(g), z - h)]) for h in depths])
        fd = np.repeat(depths, len(g))
    return sp, sn, fp, fd


def symmetry_completion(
    points,
    normals,
    is_free=None,
    angles_deg=tuple(range(0, 180, 10)),
    offsets=None,
    overlap: float = 0.004,
    penalty: float = 2.0,
    viewpoint=None,
    max_view_angle_deg: float = 50.0,
):
    """Shape completion by a vertical mirror plane (the object stands upright; W, z up).

    Candidate planes have horizontal normals at ``angles_deg`` and pass through the visual
    centroid shifted by ``offsets`` (m; default −6 … 6 cm in 5 mm steps) along the normal;
    with ``viewpoint`` (3,) only normals within ``max_view_angle_deg`` of the horizontal
    viewing direction (front–back planes: they complete the unseen back). Each mirrors the
    points and normals; its score is the fraction of mirrored points within ``overlap`` (m)
    of a visual point (a symmetric object maps its seen top onto itself) minus ``penalty`` ×
    the fraction that ``is_free`` (a callable (M, 3) → bool mask, e.g. the camera's free
    space) says cannot be on the object. Returns the best plane's mirrored points (K, 3) and
    outward normals (K, 3) that are neither near a visual point nor free, and the plane
    ``(normal (3,), offset m)``; empty arrays and None when no plane scores above 0.
    """
    from scipy.spatial import cKDTree

    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    if len(p) < 10:
        return np.empty((0, 3)), np.empty((0, 3)), None
    if offsets is None:
        offsets = np.arange(-0.06, 0.0601, 0.005)
    tree = cKDTree(p)
    c = p.mean(axis=0)
    view = None
    if viewpoint is not None:
        view = c - np.asarray(viewpoint, dtype=np.float64).reshape(3)
        view[2] = 0.0
        view = view / max(np.linalg.norm(view), 1e-9)
    best = (0.0, None)
    for a in np.radians(angles_deg):
        m = np.array([np.cos(a), np.sin(a), 0.0])
        if view is not None and abs(m @ view) < np.cos(np.radians(max_view_angle_deg)):
            continue
        for t in offsets:
            d = float(m @ c + t)
            q = p - 2.0 * (p @ m - d)[:, None] * m
            near = tree.query(q, distance_upper_bound=overlap)[0] < overlap
            score = near.mean()
            if is_free is not None:
                score -= penalty * np.mean(is_free(q))
            if score > best[0]:
                best = (score, (m, d))
    if best[1] is None:
        return np.empty((0, 3)), np.empty((0, 3)), None
    m, d = best[1]
    q = p - 2.0 * (p @ m - d)[:, None] * m
    qn = n - 2.0 * (n @ m)[:, None] * m
    keep = tree.query(q)[0] > 2.0 * overlap
    if is_free is not None:
        keep &= ~is_free(q)
    return q[keep], qn[keep], (m, d)
