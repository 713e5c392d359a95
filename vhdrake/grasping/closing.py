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
    grid, grid_pts, table, radius, sdf, R, o, support, k_hit, levels: int, window: int = 6
):
    """Closes digits whose closing first meets the support (the table) with a distal segment.

    A tendon finger stopped by the table keeps pulling: the proximal joint flexes on and the
    distal joints deviate from the free closing as little as they must (least squares in
    joint angle) so that no segment enters the table (the tip slides along it), until a
    segment meets the object or no distal configuration clears the table. ``grid`` (K, C, n)
    and ``grid_pts`` (K, C, n, s, 3): the configurations of :func:`support_grid` (``levels``
    angles per distal joint) and their segment samples in the palm frame P; ``table``
    (K, n): the free closing, rad; the digits slide from step ``k_hit`` (H,) (the step that
    reached the table), ``window`` steps per round. ``R`` (H, 3, 3), ``o`` (H, 3): palm poses
    in the mesh frame O; ``radius``: capsule radius, m. Returns joint angles (H, n) where the
    digits stop (the free closing's step k_hit − 1 when they cannot slide), touch (H, n) bool
    and the deepest axis point per touching segment (H, n, 3) in O."""
    H = len(R)
    K, C, n, s = grid_pts.shape[:4]
    nP = np.einsum("hji,j->hi", R, support.normal)  # the plane normal in P, per hand
    c0 = o @ support.normal + support.offset - radius
    # Segment end points: joint j's origin depends on the step and the first j − 1 distal
    # joints (the height is linear along a segment, so its ends bound it).
    ends = [
        (grid_pts[:, :: levels ** (n - max(j, 1)), j, 0], levels ** (n - max(j, 1)))
        for j in range(n)
    ]
    ends.append((grid_pts[:, :, n - 1, s - 1], 1))
    cost = np.sum((grid[..., 1:] - table[:, None, 1:]) ** 2, axis=-1)  # (K, C)
    theta = table[np.maximum(k_hit - 1, 0)].copy()
    touch = np.zeros((H, n), dtype=bool)
    deepest = np.zeros((H, n, 3))
    a_next = np.asarray(k_hit).copy()
    act = np.flatnonzero(a_next < K)
    while len(act):
        k0 = int(a_next[act].min())
        k1 = min(K, k0 + window)
        h = np.full((len(act), k1 - k0, C), np.inf)
        for p, rep in ends:
            hp = np.einsum("hi,kci->hkc", nP[act], p[k0:k1]) + c0[act, None, None]
            h = np.minimum(h, np.repeat(hp, rep, axis=2) if rep > 1 else hp)
        masked = np.where(h >= 0, cost[None, k0:k1], np.inf)
        mstar = np.argmin(masked, axis=2)  # (A, W) least deviation that clears the table
        clear = np.isfinite(np.take_along_axis(masked, mstar[..., None], axis=2)[..., 0])
        steps = np.arange(k0, k1)[None, :]
        rng = steps >= a_next[act, None]
        bad = rng & ~clear
        stop = np.where(bad.any(1), k0 + np.argmax(bad, axis=1), K)
        valid = rng & (steps < stop[:, None])
        hh, kk = np.nonzero(valid)
        pts = grid_pts[k0 + kk, mstar[hh, kk]]  # (V, n, s, 3)
        pts_O = np.einsum("vij,vnsj->vnsi", R[act[hh]], pts) + o[act[hh]][:, None, None, :]
        pen = sdf(pts_O.reshape(-1, 3)).reshape(pts.shape[:-1]) + radius  # (V, n, s)
        seg = pen.max(axis=-1) >= 0  # (V, n)
        hit = np.zeros(valid.shape, dtype=bool)
        hit[hh, kk] = seg.any(axis=1)
        has = hit.any(axis=1)
        first = np.argmax(hit, axis=1)
        # The last configuration clear of object and table stands; later ones wait.
        last = np.where(has, k0 + first, np.minimum(stop, k1)) - 1
        moved = last >= a_next[act]
        mv = np.flatnonzero(moved)
        theta[act[mv]] = grid[last[mv], mstar[mv, last[mv] - k0]]
        entry = np.full(valid.shape, -1)
        entry[hh, kk] = np.arange(len(hh))
        hit_rows = np.flatnonzero(has)
        v = entry[hit_rows, first[hit_rows]]
        if len(v):
            arg = np.argmax(pen[v], axis=-1)  # (S, n) deepest sample per segment
            q = np.take_along_axis(pts_O[v], arg[..., None, None], axis=2)[:, :, 0, :]
            touch[act[hit_rows]] = seg[v]
            deepest[act[hit_rows]] = np.where(seg[v][..., None], q, 0.0)
        done = has | (stop < k1) | (k1 >= K)
        a_next[act] = k1
        act = act[~done]
    return theta, touch, deepest
