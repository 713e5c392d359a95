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
optical axis); depth is the z coordinate in C, in metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
        col, row = np.floor(u), np.floor(v)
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

    def free_space_points(self, stride: int = 8, offsets=(0.01, 0.02, 0.04)) -> np.ndarray:
        """Points (M, 3) in W on the rays of every ``stride``-th pixel (rows and columns) that
        saw a surface, at each distance of ``offsets`` (m, along the ray) in front of it."""
        if stride < 1:
            raise ValueError(f"stride: expected ≥ 1, got {stride}")
        offsets = np.asarray(offsets, dtype=np.float64).reshape(-1)
        if offsets.size == 0 or not np.all(np.isfinite(offsets) & (offsets > 0)):
            raise ValueError(f"offsets: expected positive distances in m, got {offsets}")
        rows, cols = np.mgrid[0 : self.depth.shape[0] : stride, 0 : self.depth.shape[1] : stride]
        z = self.depth[rows, cols]
        hit = np.isfinite(z) & (z > 0) & (z <= self.max_range)
        rows, cols, z = rows[hit], cols[hit], z[hit]
        # Ray direction in C for pixel centres, scaled so that its z component is 1.
        d = np.stack(
            [
                (cols + 0.5 - self.K[0, 2]) / self.K[0, 0],
                (rows + 0.5 - self.K[1, 2]) / self.K[1, 1],
                np.ones_like(z),
            ],
            axis=1,
        )
        length = np.linalg.norm(d, axis=1)  # ray length per unit z-depth
        points = [d * (z - s / length)[:, None] for s in offsets]
        p_C = np.concatenate(points)[np.concatenate([z - s / length for s in offsets]) > 0]
        return p_C @ self.X_WC[:3, :3].T + self.X_WC[:3, 3]
