"""Closed hands of the kinematic hand model: the :class:`ClosingResult` batch and helpers.

Public API: :class:`ClosingResult`, :class:`Digit` (re-exported by
:mod:`vhdrake.grasping.hand`), :func:`first_stops`, :func:`support_grid`,
:func:`slide_on_support`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from vhdrake.control.tendon import TendonParams
from vhdrake.grasping.sdf import MeshSdf, field_at


@dataclass(frozen=True)
class Digit:
    """One tendon chain (a finger or the thumb) in the palm frame P.

    Fields: ``name``; ``joint_names`` (model joint names, proximal first); ``X_PJ0`` (4×4 pose
    of the first joint's frame, zero angle, in P); ``lengths`` (segment lengths, m); ``radius``
    (capsule radius, m); ``axis`` (joint axis in the link frames, unit); ``tendon``
    (:class:`TendonParams`); ``table`` (n_steps, n) free-closing joint angles, rad.
    """

    name: str
    joint_names: tuple[str, ...]
    X_PJ0: np.ndarray
    lengths: tuple[float, ...]
    radius: float
    axis: np.ndarray
    tendon: TendonParams
    table: np.ndarray
    table_points: np.ndarray | None  # (n_steps, n, s, 3) segment samples in P along the table

    @property
    def n_joints(self) -> int:
        return len(self.lengths)


@dataclass(frozen=True)
class ClosingResult:
    """Closed hands for a batch of B poses (object/mesh frame O, m).

    Fields:
        X_OP: (B, 4, 4) palm poses after settling; X_OT: (B, 4, 4) TCP poses after settling.
        travel: (B,) distance moved along the approach axis by settling (m; + = forward).
        theta: (B, 14) joint angles (rad) in ``HandModel.joint_names`` order.
        points, normals: (B, C, 3) contact points on the surface and outward unit normals.
        mask: (B, C) bool, which contact slots are real.
        links: (C,) slot names (14 segments, then ``palm0..palm{k-1}``).
        valid: (B,) False where settling failed (the hand stays in collision).
    """

    X_OP: np.ndarray
    X_OT: np.ndarray
    travel: np.ndarray
    theta: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    mask: np.ndarray
    links: tuple[str, ...]
    valid: np.ndarray

    def contacts(self, b: int) -> tuple[np.ndarray, np.ndarray]:
        """Contact points (k, 3) and outward normals (k, 3) of hand ``b``."""
        m = self.mask[b] & self.valid[b]
        return self.points[b][m], self.normals[b][m]

    @property
    def num_contacts(self) -> np.ndarray:
        return np.sum(self.mask & self.valid[:, None], axis=1)

    @property
    def distal(self) -> np.ndarray:
        """(C,) bool: which slots lie on a distal segment (a digit's last segment: a fingertip
        or the thumb's tip); the palm slots are not distal."""
        stems = [n.rstrip("0123456789") for n in self.links]
        parts = [(d, int(n[len(d) :])) for d, n in zip(stems, self.links, strict=True)]
        last: dict[str, int] = {}
        for digit, k in parts:
            last[digit] = max(last.get(digit, 0), k)
        return np.array([digit != "palm" and k == last[digit] for digit, k in parts])


def segment_axes(digit: Digit) -> tuple[np.ndarray, np.ndarray]:
    """Where each segment's capsule axis starts along the link's x axis (n,) and its length
    (n,), m: one radius past the joint to one radius short of the segment's length (the
    capsule, caps included, spans the segment)."""
    L = np.asarray(digit.lengths, dtype=float)
    r = np.minimum(digit.radius, L / 2)
    return r, L - 2 * r


def check_poses(name: str, X) -> np.ndarray:
    X = np.asarray(X, dtype=float)
    if X.shape == (4, 4):
        X = X[None]
    if X.ndim != 3 or X.shape[1:] != (4, 4) or not np.all(np.isfinite(X)):
        raise ValueError(f"{name}: expected finite (B, 4, 4) or (4, 4) poses, got {X.shape}")
    if len(X) == 0:
        raise ValueError(f"{name}: expected at least one pose")
    R = X[:, :3, :3]
    err = np.abs(np.einsum("bji,bjk->bik", R, R) - np.eye(3)).max()
    if err > 1e-6:
        raise ValueError(f"{name}: rotation blocks are not orthonormal (error {err:.2e})")
    return X


def farthest_subset(points: np.ndarray, k: int, score: np.ndarray) -> np.ndarray:
    """Indices of up to k points: the best-scored first, then farthest-point sampling."""
    if len(points) <= k:
        return np.arange(len(points))
    chosen = [int(np.argmax(score))]
    dist = np.linalg.norm(points - points[chosen[0]], axis=1)
    while len(chosen) < k:
        i = int(np.argmax(dist))
        chosen.append(i)
        dist = np.minimum(dist, np.linalg.norm(points - points[i], axis=1))
    return np.array(chosen)


def first_stops(pts_P, R, o, first, free, radius, sdf: MeshSdf, support=None):
    """The first closing step at which each of A digits stops (compiled; each digit stops
    evaluating at that step).

    ``pts_P`` (A or 1, K, n, s, 3): the digits' segment axis samples in the palm frame P at K
    closing steps (1: the same for every digit); ``R`` (A, 3, 3), ``o`` (A, 3): palm poses in
    the mesh frame O; ``first`` (A,): the first step to try; ``free`` (A, n) bool: the
    segments that may still stop (the others rest); ``radius``: capsule radius, m; ``support``:
    the table (:class:`~vhdrake.grasping.support.SupportPlane` in O) or None. A free segment
    stops where its capsule reaches the object (``sdf`` + radius ≥ 0) or the table.

    Returns ``step`` (A,) (−1: no stop), ``stopped`` (A, n) (the free segments that stop
    there), ``on_object`` (A, n) (those reaching the object) and ``deepest`` (A, n, 3): each
    object-touching segment's deepest axis sample in O (the first of equals), else 0."""
    up = np.zeros(3) if support is None else np.asarray(support.normal, dtype=float)
    offset = 0.0 if support is None else float(support.offset)
    return _first_stops(
        np.ascontiguousarray(pts_P, dtype=float),
        np.ascontiguousarray(R, dtype=float),
        np.ascontiguousarray(o, dtype=float),
        np.asarray(first, dtype=np.int64),
        np.ascontiguousarray(free, dtype=np.bool_),
        float(radius),
        sdf.values,
        sdf.origin,
        1.0 / sdf.spacing,
        up,
        offset,
        support is not None,
    )


@numba.njit(cache=True, nogil=True)
def _first_stops(pts, R, o, first, free, radius, values, origin, inv, up, offset, has_support):
    # pragma: no cover (compiled)
    A, K, n, s = R.shape[0], pts.shape[1], pts.shape[2], pts.shape[3]
    step = np.full(A, -1, np.int64)
    stopped = np.zeros((A, n), np.bool_)
    on_object = np.zeros((A, n), np.bool_)
    deepest = np.zeros((A, n, 3))
    for a in range(A):
        src = a if pts.shape[0] > 1 else 0
        for k in range(first[a], K):
            for j in range(n):
                if not free[a, j]:
                    continue
                best, block = -np.inf, -np.inf
                bx, by, bz = 0.0, 0.0, 0.0
                for i in range(s):
                    px, py, pz = pts[src, k, j, i, 0], pts[src, k, j, i, 1], pts[src, k, j, i, 2]
                    x = R[a, 0, 0] * px + R[a, 0, 1] * py + R[a, 0, 2] * pz + o[a, 0]
                    y = R[a, 1, 0] * px + R[a, 1, 1] * py + R[a, 1, 2] * pz + o[a, 1]
                    z = R[a, 2, 0] * px + R[a, 2, 1] * py + R[a, 2, 2] * pz + o[a, 2]
                    pen = field_at(values, origin, inv, x, y, z) + radius
                    if pen > best:
                        best, bx, by, bz = pen, x, y, z
                    if has_support:
                        block = max(block, radius - (up[0] * x + up[1] * y + up[2] * z + offset))
                if max(best, block) >= 0.0:
                    step[a] = k
                    stopped[a, j] = True
                    if best >= 0.0:
                        on_object[a, j] = True
                        deepest[a, j, 0], deepest[a, j, 1], deepest[a, j, 2] = bx, by, bz
            if step[a] >= 0:
                break
    return step, stopped, on_object, deepest


def support_grid(table: np.ndarray, levels: int) -> np.ndarray:
    """Joint angles (K, C, n) of a digit on the table: the proximal joint at free-closing step
    a (``table`` (K, n), rad), the distal joints on a grid of ``levels`` angles each from 0 to
    their fully closed angle (C = levels^(n − 1) combinations)."""
    K, n = table.shape
    axes = [np.linspace(0.0, table[-1, j], levels) for j in range(1, n)]
    combos = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, n - 1)
    prox = np.broadcast_to(table[:, None, :1], (K, len(combos), 1))
    return np.concatenate([prox, np.broadcast_to(combos, (K,) + combos.shape)], axis=-1)


def slide_on_support(
    grid, grid_pts, table, radius, sdf, R, o, support, k_hit, levels: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closes digits whose closing first meets the support (the table) with a distal segment.

    A tendon finger stopped by the table keeps pulling: the proximal joint flexes on and the
    distal joints deviate from the free closing as little as they must (least squares in
    joint angle) so that no segment enters the table (the tip slides along it), until a
    segment meets the object or no distal configuration clears the table. ``grid`` (K, C, n)
    and ``grid_pts`` (K, C, n, s, 3): the configurations of :func:`support_grid` (``levels``
    angles per distal joint) and their segment samples in the palm frame P; ``table``
    (K, n): the free closing, rad; the digits slide from step ``k_hit`` (H,) (the step that
    reached the table). ``R`` (H, 3, 3), ``o`` (H, 3): palm poses in the mesh frame O;
    ``radius``: capsule radius, m. Returns joint angles (H, n) where the digits stop (the
    free closing's step k_hit − 1 when they cannot slide), touch (H, n) bool and the deepest
    axis point per touching segment (H, n, 3) in O. Compiled (numba), one hand at a time."""
    H = len(R)
    n = grid_pts.shape[2]
    nP = np.einsum("hji,j->hi", R, support.normal)  # the plane normal in P, per hand
    c0 = o @ support.normal + support.offset - radius
    cost = np.sum((grid[..., 1:] - table[:, None, 1:]) ** 2, axis=-1)  # (K, C)
    # Segment j's start depends on the step and the first j − 1 distal joints only: configs
    # c and (c // rep_j) · rep_j share it (rep_j = levels^(n − max(j, 1))).
    reps = np.array([levels ** (n - max(j, 1)) for j in range(n)], dtype=np.int64)
    theta = table[np.maximum(np.asarray(k_hit) - 1, 0)].copy()
    touch = np.zeros((H, n), dtype=bool)
    deepest = np.zeros((H, n, 3))
    _slide(
        np.ascontiguousarray(grid, dtype=float),
        np.ascontiguousarray(grid_pts, dtype=float),
        cost,
        reps,
        float(radius),
        sdf.values,
        sdf.origin,
        1.0 / sdf.spacing,
        np.ascontiguousarray(R, dtype=float),
        np.ascontiguousarray(o, dtype=float),
        nP,
        c0,
        np.asarray(k_hit, dtype=np.int64),
        theta,
        touch,
        deepest,
    )
    return theta, touch, deepest


@numba.njit(cache=True, nogil=True)
def _slide(
    grid, pts, cost, reps, radius, values, origin, inv, R, o, nP, c0, k_hit, theta, touch, deepest
):  # pragma: no cover (compiled)
    K, C, n, s = pts.shape[0], pts.shape[1], pts.shape[2], pts.shape[3]
    pen = np.empty((n, s))
    for h in range(len(R)):
        for k in range(k_hit[h], K):
            # the least-deviation configuration whose segment ends clear the table
            best, cstar = np.inf, -1
            for c in range(C):
                low = np.inf
                for j in range(n + 1):
                    if j < n:
                        p = pts[k, (c // reps[j]) * reps[j], j, 0]
                    else:
                        p = pts[k, c, n - 1, s - 1]  # the tip
                    ht = nP[h, 0] * p[0] + nP[h, 1] * p[1] + nP[h, 2] * p[2] + c0[h]
                    low = min(low, ht)
                if low >= 0.0 and cost[k, c] < best:
                    best, cstar = cost[k, c], c
            if cstar < 0:
                break  # nothing clears the table: the last clear configuration stands
            hit = False
            for j in range(n):
                for i in range(s):
                    q = pts[k, cstar, j, i]
                    x = R[h, 0, 0] * q[0] + R[h, 0, 1] * q[1] + R[h, 0, 2] * q[2] + o[h, 0]
                    y = R[h, 1, 0] * q[0] + R[h, 1, 1] * q[1] + R[h, 1, 2] * q[2] + o[h, 1]
                    z = R[h, 2, 0] * q[0] + R[h, 2, 1] * q[1] + R[h, 2, 2] * q[2] + o[h, 2]
                    pen[j, i] = field_at(values, origin, inv, x, y, z) + radius
                    hit = hit or pen[j, i] >= 0.0
            if not hit:
                theta[h] = grid[k, cstar]
                continue
            for j in range(n):  # touching: the configuration before stands
                i = np.argmax(pen[j])
                if pen[j, i] >= 0.0:
                    touch[h, j] = True
                    q = pts[k, cstar, j, i]
                    for a in range(3):
                        deepest[h, j, a] = (
                            R[h, a, 0] * q[0] + R[h, a, 1] * q[1] + R[h, a, 2] * q[2] + o[h, a]
                        )
            break
