"""Free space seen by a depth camera: a ray from the camera to a depth pixel crosses no object.

A depth image is evidence of more than the surface it measures: everything between the camera
and the measured point is empty. :class:`DepthView` holds one image with its intrinsics and
pose; :meth:`DepthView.seen_free` tells which points the camera saw to be empty (to reject
touch targets on estimate sheets that cannot exist), :meth:`DepthView.free_space_points`
samples points on the pixels' rays in front of the measured surface (outside evidence for a
surface estimate).

Pixel values: a finite positive depth is a return (free up to it); ``+inf`` is "too far"
(free up to ``max_range``); NaN or ≤ 0 is unknown (masked robot pixels, too close): no
evidence. Frames: the camera frame C is Drake's (+x right, +y down, +z forward along the
optical axis); depth is the z coordinate in C, in metres. Pixels: pixel (row, col) is centred
where ``K·[x/z, y/z, 1]`` = ``(col, row, 1)`` (Drake's ``CameraInfo``, whose principal point of
a W×H image is ``((W−1)/2, (H−1)/2)``; ``DepthImageToPointCloud`` back-projects the same way).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree


@dataclass(frozen=True, kw_only=True)
class DepthView:
    """One depth image with its pinhole intrinsics and pose."""

    depth: np.ndarray  # (H, W) m, z-depth in C; +inf = too far, NaN or <= 0 = unknown
    K: np.ndarray  # (3, 3) intrinsics [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], px
    X_WC: np.ndarray  # (4, 4) pose of the camera frame C in W
    max_range: float = 3.5  # m, a "too far" pixel is free up to this depth

    def __post_init__(self):
        depth = np.asarray(self.depth, dtype=np.float64)
        if depth.ndim == 3 and depth.shape[2] == 1:
            depth = depth[:, :, 0]
        if depth.ndim != 2 or depth.size == 0:
            raise ValueError(f"depth: expected an (H, W) image, got shape {depth.shape}")
        K = np.asarray(self.K, dtype=np.float64)
        if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise ValueError(f"K: expected (3, 3) intrinsics with fx, fy > 0, got {self.K!r}")
        X = np.asarray(self.X_WC, dtype=np.float64)
        if X.shape != (4, 4) or not np.all(np.isfinite(X)):
            raise ValueError(f"X_WC: expected a finite (4, 4) pose, got shape {X.shape}")
        if not (np.isfinite(self.max_range) and self.max_range > 0):
            raise ValueError(f"max_range: expected a positive range in m, got {self.max_range}")
        object.__setattr__(self, "depth", depth)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "X_WC", X)

    @property
    def camera_position(self) -> np.ndarray:
        """p_WC (3,), m."""
        return self.X_WC[:3, 3].copy()

    def project(self, p_W) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pixel row, column (int, (N,); −1 outside the image or behind the camera) and
        z-depth in C (m, (N,)) of points ``p_W`` (N, 3)."""
        p = np.asarray(p_W, dtype=np.float64).reshape(-1, 3)
        R, t = self.X_WC[:3, :3], self.X_WC[:3, 3]
        p_C = (p - t) @ R  # R_WCᵀ (p − p_WC), row-wise
        z = p_C[:, 2]
        h, w = self.depth.shape
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.K[0, 0] * p_C[:, 0] / z + self.K[0, 2]
            v = self.K[1, 1] * p_C[:, 1] / z + self.K[1, 2]
        col, row = np.floor(u + 0.5), np.floor(v + 0.5)  # pixel centres at integer (u, v)
        inside = (z > 0) & (col >= 0) & (col < w) & (row >= 0) & (row < h)
        row = np.where(inside, row, -1).astype(int)
        col = np.where(inside, col, -1).astype(int)
        return row, col, z

    def seen_free(self, p_W, margin: float = 0.005) -> np.ndarray:
        """(N,) bool: the camera saw ``p_W`` (N, 3) to be empty — it projects into the image
        and lies more than ``margin`` (m) in front of the depth measured at its pixel (or of
        ``max_range`` for a "too far" pixel). Unknown pixels and points outside the view are
        not free."""
        if not (np.isfinite(margin) and margin >= 0):
            raise ValueError(f"margin: expected a non-negative distance in m, got {margin}")
        row, col, z = self.project(p_W)
        inside = row >= 0
        measured = np.full(len(z), np.nan)
        measured[inside] = self.depth[row[inside], col[inside]]
        limit = np.where(np.isposinf(measured), self.max_range, measured)
        with np.errstate(invalid="ignore"):
            return inside & (limit > 0) & (z < limit - margin)

    def _pixel_rays(self, stride: int) -> tuple[np.ndarray, np.ndarray]:
        """Rays (M, 3) in C, scaled to z = 1, of every ``stride``-th pixel (rows and columns)
        with a return (finite depth in (0, max_range]), and their depths (M,), m."""
        if stride < 1:
            raise ValueError(f"stride: expected ≥ 1, got {stride}")
        rows, cols = np.mgrid[0 : self.depth.shape[0] : stride, 0 : self.depth.shape[1] : stride]
        z = self.depth[rows, cols]
        hit = np.isfinite(z) & (z > 0) & (z <= self.max_range)
        rows, cols, z = rows[hit], cols[hit], z[hit]
        d = np.stack(
            [
                (cols - self.K[0, 2]) / self.K[0, 0],
                (rows - self.K[1, 2]) / self.K[1, 1],
                np.ones_like(z),
            ],
            axis=1,
        )
        return d, z

    def _to_world(self, p_C: np.ndarray) -> np.ndarray:
        return p_C @ self.X_WC[:3, :3].T + self.X_WC[:3, 3]

    def points_W(self, stride: int = 1) -> np.ndarray:
        """The measured surface points (M, 3) in W of every ``stride``-th pixel with a return
        (finite depth in (0, max_range]), back-projected as Drake's ``DepthImageToPointCloud``."""
        d, z = self._pixel_rays(stride)
        return self._to_world(d * z[:, None])

    def _ray_points(self, stride: int, offsets) -> tuple[np.ndarray, np.ndarray]:
        """Points (M, 3) in W on the pixels' rays ``offsets`` m (along the ray) in front of
        what they hit, offset by offset, and each point's offset (M,), m."""
        offsets = np.asarray(offsets, dtype=np.float64).reshape(-1)
        if offsets.size == 0 or not np.all(np.isfinite(offsets) & (offsets > 0)):
            raise ValueError(f"offsets: expected positive distances in m, got {offsets}")
        d, z = self._pixel_rays(stride)
        length = np.linalg.norm(d, axis=1)  # ray length per unit z-depth
        depths = [z - s / length for s in offsets]
        keep = [t > 0 for t in depths]  # in front of the camera
        p_C = np.concatenate([d[k] * t[k, None] for t, k in zip(depths, keep, strict=True)])
        offset = np.concatenate(
            [np.full(int(k.sum()), s) for s, k in zip(offsets, keep, strict=True)]
        )
        return self._to_world(p_C), offset

    def free_space_points(self, stride: int = 8, offsets=(0.01, 0.02, 0.04)) -> np.ndarray:
        """Points (M, 3) in W on the rays of every ``stride``-th pixel (rows and columns) that
        saw a surface, at each distance of ``offsets`` (m, along the ray) in front of it."""
        return self._ray_points(stride, offsets)[0]

    def free_evidence(
        self,
        lower,
        upper,
        stride: int = 2,
        offsets=(0.01, 0.02, 0.04),
        voxel: float = 0.01,
        near_points=None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Outside evidence for a surface estimate inside the box ``lower``/``upper`` (W, m).

        Points (M, 3) from :meth:`free_space_points` within the box, one per ``voxel`` (m; the
        farthest from the measured surface), with distances (M,), m: each point's offset along
        its ray, at most its distance to the nearest of ``near_points`` (N, 3) (e.g. the
        object's visual points; a ray grazing the object passes closer to it than its
        offset).
        """
        lo, hi = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
        if lo.shape != (3,) or hi.shape != (3,) or np.any(hi <= lo):
            raise ValueError(f"lower/upper: expected a box with lower < upper, got {lo}, {hi}")
        if not (np.isfinite(voxel) and voxel > 0):
            raise ValueError(f"voxel: expected a positive edge in m, got {voxel}")
        p, d = self._ray_points(stride, offsets)
        inside = np.all((p >= lo) & (p <= hi), axis=1)
        p, d = p[inside], d[inside]
        if len(p) == 0:
            return np.empty((0, 3)), np.empty(0)
        key = np.floor((p - lo) / voxel).astype(np.int64)
        order = np.lexsort((-d, key[:, 2], key[:, 1], key[:, 0]))
        k = key[order]
        first = np.ones(len(k), dtype=bool)
        first[1:] = np.any(k[1:] != k[:-1], axis=1)
        p, d = p[order][first], d[order][first]
        if near_points is not None and len(near_points):
            nn, _ = cKDTree(np.asarray(near_points, dtype=np.float64).reshape(-1, 3)).query(p)
            d = np.minimum(d, nn)
        return p, d

    def free_radius(self, p_W, radii=(0.005, 0.01, 0.02, 0.04), floor_z=None) -> np.ndarray:
        """(N,) m: for each point of ``p_W`` (N, 3) the largest of ``radii`` (ascending) such
        that 26 points on the sphere of that radius around it (and the point) are
        :meth:`seen_free` with no margin, or lie below ``floor_z`` (the table: nothing of the
        object is there); 0 when none. A lower bound on the distance to anything the camera
        did not see as empty, sampled on the sphere."""
        p = np.asarray(p_W, dtype=np.float64).reshape(-1, 3)
        radii = np.sort(np.asarray(radii, dtype=np.float64).reshape(-1))
        g = np.stack(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1]), -1).reshape(-1, 3)
        dirs = (
            g[np.any(g != 0, axis=1)] / np.linalg.norm(g[np.any(g != 0, axis=1)], axis=1)[:, None]
        )

        def free(q):
            ok = self.seen_free(q.reshape(-1, 3), margin=0.0)
            if floor_z is not None:
                ok |= q.reshape(-1, 3)[:, 2] < floor_z
            return ok.reshape(q.shape[:-1])

        out = np.zeros(len(p))
        alive = free(p)
        for r in radii:
            alive &= np.all(free(p[:, None, :] + r * dirs[None]), axis=1)
            out[alive] = r
        return out


def object_free_evidence(
    view: DepthView,
    points,
    floor_z: float | None = None,
    padding: float = 0.02,
    stride: int = 2,
    voxel: float = 0.015,
    scale: float = 1.0,
    ball: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """The camera's free space around an object, as outside evidence for its estimate.

    ``points`` (N, 3): what is known of the object (visual points, contacts; W, m). The box is
    their bounding box padded by ``padding`` m and 15 % of their extent (the estimate's mesh
    box), above ``floor_z`` + 2 mm when given (the table top: its own pixels are no evidence
    about the object; a box wholly below it gives no evidence). Returns points (M, 3) and
    distances (M,) in m
    (:meth:`DepthView.free_evidence`, distances × ``scale``). ``ball``: the distances are
    instead the conservative :meth:`DepthView.free_radius` (the table below ``floor_z`` counts
    as free); points with none are dropped.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) == 0:
        raise ValueError("points: expected at least one object point")
    lo, hi = p.min(axis=0), p.max(axis=0)
    pad = max(padding, 0.15 * float(np.max(hi - lo)))
    lo, hi = lo - pad, hi + pad
    if floor_z is not None:
        lo[2] = max(lo[2], floor_z + 0.002)
        if lo[2] >= hi[2]:  # the whole box lies below the floor: nothing to say
            return np.empty((0, 3)), np.empty(0)
    fp, fd = view.free_evidence(lo, hi, stride=stride, voxel=voxel, near_points=p)
    if ball:
        fd = view.free_radius(fp, floor_z=floor_z)
        fp, fd = fp[fd > 0], fd[fd > 0]
    return fp, scale * fd
