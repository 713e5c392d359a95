"""Compact curve skeleton of a mesh for the skeleton-based grasp planner (§4.2.4).

Our own skeleton, not the mean-curvature-flow skeleton of Vahrenkamp et al. (2018): surface
samples are sliced along the mesh's principal axis (PCA), every slice is split into connected
clusters (single linkage), cluster centroids of neighbouring slices are joined into chains,
and each chain is split into straight segments by Ramer–Douglas–Peucker simplification.

Public API: :class:`Skeleton`, :func:`curve_skeleton` (re-exported by
:mod:`vhdrake.grasping.candidates`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from vhdrake import objects


def as_mesh(mesh) -> trimesh.Trimesh:
    """``mesh`` (a Trimesh or an ObjectModel) as a non-degenerate Trimesh, else ValueError."""
    if isinstance(mesh, objects.ObjectModel):
        mesh = mesh.mesh
    if not isinstance(mesh, trimesh.Trimesh):
        raise ValueError(f"mesh: expected a trimesh.Trimesh, got {type(mesh).__name__}")
    if len(mesh.faces) == 0 or mesh.area <= 0 or not np.all(np.isfinite(mesh.vertices)):
        raise ValueError("mesh: expected a non-degenerate triangle mesh (faces, positive area)")
    return mesh


def as_rng(rng) -> np.random.Generator:
    """A numpy Generator from a Generator, an int seed or None (seed 0), else ValueError."""
    if rng is None:
        return np.random.default_rng(0)
    if isinstance(rng, int | np.integer):
        return np.random.default_rng(int(rng))
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng: expected a numpy Generator, an int seed or None, got {rng!r}")
    return rng


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


@dataclass(frozen=True)
class Skeleton:
    """Curve skeleton: ``nodes`` (M, 3) in W, straight ``segments`` (S, 2) node index pairs,
    and ``ends`` (E,) indices of chain end nodes with ``end_directions`` (E, 3), unit vectors
    pointing out of the object along the chain at each end."""

    nodes: np.ndarray
    segments: np.ndarray
    ends: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    end_directions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


def _rdp(points: np.ndarray, tol: float) -> list[int]:
    """Ramer–Douglas–Peucker: indices of the kept vertices of a polyline."""
    if len(points) <= 2:
        return list(range(len(points)))
    a, b = points[0], points[-1]
    ab = b - a
    L = np.linalg.norm(ab)
    rel = points - a
    if L < 1e-12:
        d = np.linalg.norm(rel, axis=1)
    else:
        d = np.linalg.norm(np.cross(rel, ab / L), axis=1)
    i = int(np.argmax(d))
    if d[i] <= tol:
        return [0, len(points) - 1]
    left = _rdp(points[: i + 1], tol)
    right = _rdp(points[i:], tol)
    return left[:-1] + [i + r for r in right]


def curve_skeleton(
    mesh, slice_width: float = 0.01, tolerance: float = 0.006, n_samples: int = 4000, rng=None
) -> Skeleton:
    """Compact curve skeleton of ``mesh`` (see the module docstring), in the mesh's frame."""
    mesh = as_mesh(mesh)
    if not (slice_width > 0 and tolerance > 0):
        raise ValueError("slice_width and tolerance: expected lengths > 0 m")
    pts, _ = objects.sample_surface(mesh, n_samples, as_rng(rng))
    c = pts.mean(axis=0)
    _, _, Vt = np.linalg.svd(pts - c, full_matrices=False)
    axis = Vt[0]
    s = (pts - c) @ axis
    bins = np.floor((s - s.min()) / slice_width).astype(int)
    link = 2.5 * slice_width
    nodes, node_bin = [], []
    for k in range(bins.max() + 1):
        P = pts[bins == k]
        if len(P) < 3:
            continue
        pairs = cKDTree(P).query_pairs(link, output_type="ndarray")
        A = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(P),) * 2)
        ncomp, lab = connected_components(A, directed=False)
        for j in range(ncomp):
            Q = P[lab == j]
            if len(Q) >= 3:
                nodes.append(Q.mean(axis=0))
                node_bin.append(k)
    nodes = np.asarray(nodes).reshape(-1, 3)
    node_bin = np.asarray(node_bin)
    if len(nodes) < 2:
        return Skeleton(nodes=nodes, segments=np.zeros((0, 2), dtype=int))
    # Chains: link each node to the nearest node of the next occupied slice (within reach).
    nxt = -np.ones(len(nodes), dtype=int)
    has_prev = np.zeros(len(nodes), dtype=bool)
    for i in range(len(nodes)):
        cand = np.flatnonzero((node_bin > node_bin[i]) & (node_bin <= node_bin[i] + 2))
        if len(cand) == 0:
            continue
        d = np.linalg.norm(nodes[cand] - nodes[i], axis=1)
        j = cand[np.argmin(d)]
        if d.min() < 4 * slice_width and not has_prev[j]:
            nxt[i], has_prev[j] = j, True
    segments, ends, dirs = [], [], []
    for i in np.flatnonzero(~has_prev):
        chain = [i]
        while nxt[chain[-1]] >= 0:
            chain.append(nxt[chain[-1]])
        if len(chain) < 2:
            continue
        keep = [chain[k] for k in _rdp(nodes[chain], tolerance)]
        segments += list(zip(keep[:-1], keep[1:], strict=True))
        ends += [keep[0], keep[-1]]
        dirs += [_unit(nodes[keep[0]] - nodes[keep[1]]), _unit(nodes[keep[-1]] - nodes[keep[-2]])]
    return Skeleton(
        nodes=nodes,
        segments=np.asarray(segments, dtype=int).reshape(-1, 2),
        ends=np.asarray(ends, dtype=int),
        end_directions=np.asarray(dirs).reshape(-1, 3),
    )
