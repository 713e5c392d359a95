"""Features of the learned grasp metric: a voxel grid aligned with the grasp pose.

Per grasp, a cube of ``FeatureParams.side`` m (30 cm) centred on the candidate's TCP pose and
aligned with its axes (the grasp frame T) is sampled at ``size``³ (32³) voxel centres with two
channels:

0. **distance** to the nearest fused (visual + tactile) point, encoded
   ``1 − min(d, distance_max) / distance_max`` (1 on a point, 0 at ``distance_max`` and beyond);
1. **potential** — the GPIS mean (> 0 inside, ≈ signed distance near the surface, m), encoded
   ``(clip(f / potential_scale, −1, 1) + 1) / 2`` (1 deep inside, ½ on the surface, 0 free).

Both encodings are 0 in free space far from the data, and that is the value outside the scene's
lattice: the lattice (:func:`feature_lattice`) reaches ``margin`` m (15 cm) beyond the fused
points' bounding box, so with ``distance_max ≤ margin`` the distance channel is exactly 0 there,
and the potential is taken as free space (no data can put a surface that far out).

Exact features (the GPIS mean at every grid point and the exact nearest-point distance) cost
~20 ms per grasp; :func:`grasp_grids` instead resamples the per-scene lattice (encoded once,
:func:`encode_lattice`) trilinearly in a compiled kernel, batched over grasps
(:func:`grasp_grids_torch` does the same with ``torch.nn.functional.grid_sample``).
:func:`exact_grids` computes the exact features for validation (:func:`compare_grids`).
Frames: W world, T the grasp (TCP) frame; poses are (N, 3, 4) ``[R | t]`` of T in W, metres.
The output grid is ``[n, channel, a, b, c]`` with voxel ``(a, b, c)`` at
``t + R · (u_a, u_b, u_c)``, ``u_i = (i + ½) · side / size − side / 2``.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numba
import numpy as np
import torch
import torch.nn.functional as F
from scipy.spatial import cKDTree

CHANNELS = ("distance", "potential")


@dataclass(frozen=True, kw_only=True)
class FeatureParams:
    """The grasp-aligned voxel grid and its encoding (units in comments)."""

    size: int = 32  # voxels per axis (count)
    side: float = 0.30  # cube edge, m
    distance_max: float = 0.10  # distance truncation, m (≤ the lattice margin)
    potential_scale: float = 0.05  # GPIS mean clipped at ± this, m

    def __post_init__(self):
        if not (isinstance(self.size, int) and 2 <= self.size <= 128):
            raise ValueError(f"size: expected an integer in 2…128, got {self.size!r}")
        for name in ("side", "distance_max", "potential_scale"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name}: expected a positive length in m, got {v!r}")

    def local_points(self) -> np.ndarray:
        """Voxel centres (size³, 3) in the grasp frame T, m, ``[a, b, c]`` in C order."""
        u = (np.arange(self.size) + 0.5) * self.side / self.size - 0.5 * self.side
        return np.stack(np.meshgrid(u, u, u, indexing="ij"), axis=-1).reshape(-1, 3)


def feature_lattice(est, fused_points, n: int, margin: float, chunk: int = 32768) -> dict:
    """Dense features on an n³ cube (W) around the bounding box of ``fused_points`` (N, 3; the
    visual and tactile points) grown by ``margin`` m on every side: ``lattice_potential``
    (the GPIS mean, > 0 inside) and ``lattice_distance`` (m, to the nearest fused point), both
    float16 ``[i, j, k]`` at ``lattice_origin + lattice_spacing · (i, j, k)``."""
    p = np.asarray(fused_points, float).reshape(-1, 3)
    lo, hi = p.min(axis=0), p.max(axis=0)
    side = float(np.max(hi - lo)) + 2 * margin
    spacing = side / (n - 1)
    origin = 0.5 * (lo + hi) - 0.5 * side
    axis = np.arange(n) * spacing
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3) + origin
    pot = np.concatenate([est.mean(grid[s : s + chunk]) for s in range(0, len(grid), chunk)])
    dist, _ = cKDTree(p).query(grid)
    return dict(
        lattice_origin=origin,
        lattice_spacing=np.float64(spacing),
        lattice_potential=pot.astype(np.float16).reshape(n, n, n),
        lattice_distance=dist.astype(np.float16).reshape(n, n, n),
    )


def fused_points(estimate) -> np.ndarray:
    """The visual and tactile points (N, 3, W, m) a :class:`GpisEstimate` was fitted to, without
    the support prior's synthetic points (the GPIS stacks visual, support, tactile points)."""
    if estimate.gpis is None:
        raise ValueError(f"estimate: expected a fitted GPIS, got an empty one ({estimate.status})")
    pts = np.asarray(estimate.gpis.contact_points, float).reshape(-1, 3)
    nv, nc = int(estimate.num_visual), int(estimate.num_contacts)
    if nv + nc > len(pts):
        raise ValueError(f"estimate: {nv} visual + {nc} contacts but {len(pts)} GPIS points")
    return np.vstack([pts[:nv], pts[len(pts) - nc :]])


def encode_distance(d, params: FeatureParams):
    """Distance (m) → ``1 − min(d, distance_max) / distance_max`` (numpy or torch)."""
    if isinstance(d, torch.Tensor):
        return 1.0 - torch.clamp(d, min=0.0, max=params.distance_max) / params.distance_max
    return 1.0 - np.clip(d, 0.0, params.distance_max) / params.distance_max


def encode_potential(f, params: FeatureParams):
    """GPIS mean (m) → ``(clip(f / potential_scale, −1, 1) + 1) / 2`` (numpy or torch)."""
    if isinstance(f, torch.Tensor):
        return 0.5 * (torch.clamp(f / params.potential_scale, -1.0, 1.0) + 1.0)
    return 0.5 * (np.clip(f / params.potential_scale, -1.0, 1.0) + 1.0)


def encode_lattice(distance, potential, params: FeatureParams) -> torch.Tensor:
    """The encoded lattice (2, n, n, n) float32 from its raw ``distance`` / ``potential``
    (n, n, n) arrays (m; any float dtype)."""
    d = torch.as_tensor(np.asarray(distance, np.float32))
    f = torch.as_tensor(np.asarray(potential, np.float32))
    if d.ndim != 3 or d.shape != f.shape or len(set(d.shape)) != 1:
        raise ValueError(f"lattice: expected two equal n³ arrays, got {d.shape} and {f.shape}")
    return torch.stack([encode_distance(d, params), encode_potential(f, params)]).contiguous()


def _as_poses(poses) -> np.ndarray:
    p = np.asarray(poses, np.float64)
    if p.ndim == 3 and p.shape[1:] == (4, 4):
        p = p[:, :3, :]
    if p.ndim != 3 or p.shape[1:] != (3, 4) or not np.all(np.isfinite(p)):
        raise ValueError(f"poses: expected finite (N, 3, 4) or (N, 4, 4) poses, got {p.shape}")
    return p


def grid_points_W(poses, params: FeatureParams) -> np.ndarray:
    """World positions (N, size³, 3) of the voxel centres of N grasps (poses (N, 3, 4), W)."""
    p = _as_poses(poses)
    u = params.local_points()
    return np.einsum("nij,mj->nmi", p[:, :, :3], u) + p[:, None, :, 3]


@numba.njit(cache=True, nogil=True, inline="always")
def _corner(lattice, ch, i, j, k):  # pragma: no cover (compiled)
    """``lattice[ch, i, j, k]``, 0 outside the lattice."""
    n = lattice.shape[1]
    if 0 <= i < n and 0 <= j < n and 0 <= k < n:
        return lattice[ch, i, j, k]
    return 0.0


@numba.njit(cache=True, nogil=True, fastmath=True)
def _sample_lattice(lattice, t, r, u, out):  # pragma: no cover (compiled)
    """Trilinear samples of ``lattice`` (c, n, n, n) at ``t[m] + r[m] @ (u_a, u_b, u_c)`` for
    every grasp m and voxel (a, b, c), into ``out`` (N, c, s, s, s); all in lattice index
    units. A corner outside the lattice contributes 0 (``grid_sample``'s zero padding)."""
    n_ch, n = lattice.shape[0], lattice.shape[1]
    s = len(u)
    for m in range(t.shape[0]):
        for a in range(s):
            for b in range(s):
                for c in range(s):
                    x = t[m, 0] + r[m, 0, 0] * u[a] + r[m, 0, 1] * u[b] + r[m, 0, 2] * u[c]
                    y = t[m, 1] + r[m, 1, 0] * u[a] + r[m, 1, 1] * u[b] + r[m, 1, 2] * u[c]
                    z = t[m, 2] + r[m, 2, 0] * u[a] + r[m, 2, 1] * u[b] + r[m, 2, 2] * u[c]
                    if 0.0 <= x < n - 1 and 0.0 <= y < n - 1 and 0.0 <= z < n - 1:  # all 8 in
                        i, j, k = int(x), int(y), int(z)
                        tx, ty, tz = x - i, y - j, z - k
                        for ch in range(n_ch):
                            g = lattice[ch]
                            c00 = g[i, j, k] + tz * (g[i, j, k + 1] - g[i, j, k])
                            c01 = g[i, j + 1, k] + tz * (g[i, j + 1, k + 1] - g[i, j + 1, k])
                            c10 = g[i + 1, j, k] + tz * (g[i + 1, j, k + 1] - g[i + 1, j, k])
                            c11 = g[i + 1, j + 1, k] + tz * (
                                g[i + 1, j + 1, k + 1] - g[i + 1, j + 1, k]
                            )
                            c0 = c00 + ty * (c01 - c00)
                            out[m, ch, a, b, c] = c0 + tx * (c10 + ty * (c11 - c10) - c0)
                    elif -1.0 < x < n and -1.0 < y < n and -1.0 < z < n:  # at the border
                        fx, fy, fz = np.floor(x), np.floor(y), np.floor(z)
                        i, j, k = int(fx), int(fy), int(fz)
                        tx, ty, tz = x - fx, y - fy, z - fz
                        for ch in range(n_ch):
                            v = 0.0
                            for q in range(8):  # corner (di, dj, dk) = the bits of q
                                di, dj, dk = q >> 2, (q >> 1) & 1, q & 1
                                w = (tx if di else 1.0 - tx) * (ty if dj else 1.0 - ty)
                                w *= tz if dk else 1.0 - tz
                                v += w * _corner(lattice, ch, i + di, j + dj, k + dk)
                            out[m, ch, a, b, c] = v
                    else:
                        for ch in range(n_ch):
                            out[m, ch, a, b, c] = 0.0


def grasp_grids(
    lattice: torch.Tensor, origin, spacing: float, poses, params: FeatureParams, workers: int = 1
):
    """Features (N, 2, size, size, size) float32 of N grasps (poses (N, 3, 4) of T in W) from
    one scene's encoded ``lattice`` (2, n, n, n) with corner ``origin`` (3,, W, m) and
    ``spacing`` m: trilinear, 0 outside the lattice (free space, see the module docstring).
    A compiled kernel (:func:`_sample_lattice`: 1.5–2× faster than ``grid_sample`` on one
    core, the same values to float32 rounding, :func:`grasp_grids_torch`); it releases the
    GIL, so ``workers`` > 1 threads split the grasps between them (the same values)."""
    p = _as_poses(poses)
    n_grasps, s = len(p), params.size
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers: expected an integer ≥ 1 threads, got {workers!r}")
    if n_grasps == 0:
        return torch.zeros((0, 2, s, s, s))
    _check_lattice(lattice, spacing)
    # Lattice index coordinates of the voxels: t + R·u in W → (t − origin + R·u) / spacing.
    t = (p[:, :, 3] - np.asarray(origin, np.float64).reshape(3)) / spacing
    r = np.ascontiguousarray(p[:, :, :3] / spacing)
    u = params.local_points()[:s, 2].copy()
    out = np.empty((n_grasps, 2, s, s, s), np.float32)
    lat = np.ascontiguousarray(lattice.detach().numpy(), dtype=np.float32)  # no copy if encoded
    bounds = np.linspace(0, n_grasps, min(workers, n_grasps) + 1).astype(int)
    if len(bounds) == 2:
        _sample_lattice(lat, t, r, u, out)
    else:
        with ThreadPoolExecutor(len(bounds) - 1) as pool:
            done = [
                pool.submit(_sample_lattice, lat, t[a:b], r[a:b], u, out[a:b])
                for a, b in zip(bounds[:-1], bounds[1:], strict=True)
            ]
            for f in done:
                f.result()
    return torch.from_numpy(out)


def _check_lattice(lattice: torch.Tensor, spacing: float) -> None:
    if lattice.ndim != 4 or lattice.shape[0] != 2:
        raise ValueError(f"lattice: expected an encoded (2, n, n, n) lattice, got {lattice.shape}")
    if not (np.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing: expected a positive lattice spacing in m, got {spacing!r}")


def grasp_grids_torch(lattice: torch.Tensor, origin, spacing: float, poses, params):
    """:func:`grasp_grids` with ``torch.nn.functional.grid_sample`` (the reference)."""
    p = _as_poses(poses)
    n_grasps, s = len(p), params.size
    if n_grasps == 0:
        return torch.zeros((0, 2, s, s, s))
    _check_lattice(lattice, spacing)
    n = lattice.shape[1]
    # Lattice index coordinates (i, j, k) of every voxel, computed in float64 then normalised
    # to [-1, 1] (align_corners=True: -1 and 1 are the first and last lattice nodes).
    rel = p.copy()
    rel[:, :, 3] -= np.asarray(origin, np.float64).reshape(3)
    # grid_sample's last grid axis is (x → W, y → H, z → D); the lattice is [i, j, k] = D, H, W,
    # so the rows (lattice axes) are reversed. The grid is separable: t + R·u = t + Σ_a R[:, a]·u_a.
    rel = rel[:, ::-1, :] * (2.0 / (spacing * (n - 1)))
    cols = torch.as_tensor(rel[:, :, :3].transpose(0, 2, 1).copy(), dtype=torch.float32)
    shift = torch.as_tensor(rel[:, :, 3] - 1.0, dtype=torch.float32)
    u = torch.as_tensor(params.local_points()[:s, 2], dtype=torch.float32)
    ax = cols[:, :, None, :] * u[None, None, :, None]  # (N, 3 grasp axes, s, 3)
    g = (shift[:, None, None, :] + ax[:, 0, :, None, :] + ax[:, 1, None, :, :])[:, :, :, None, :]
    g = (g + ax[:, 2, None, None, :, :]).reshape(1, n_grasps * s, s, s, 3)
    out = F.grid_sample(lattice[None], g, mode="bilinear", padding_mode="zeros", align_corners=True)
    return out[0].reshape(2, n_grasps, s, s, s).transpose(0, 1).contiguous()


def batch_grids(lattices, origins, spacings, scene_of, poses, params: FeatureParams):
    """Features (N, 2, s, s, s) of N grasps from several scenes: grasp ``m`` uses
    ``lattices[scene_of[m]]`` (a sequence of encoded lattices) with its origin and spacing."""
    p = _as_poses(poses)
    scene_of = np.asarray(scene_of, np.int64).reshape(-1)
    if len(scene_of) != len(p):
        raise ValueError(f"scene_of: expected {len(p)} scene indices, got {len(scene_of)}")
    s = params.size
    out = torch.empty((len(p), 2, s, s, s))
    for k in np.unique(scene_of):
        rows = np.flatnonzero(scene_of == k)
        out[rows] = grasp_grids(lattices[k], origins[k], float(spacings[k]), p[rows], params)
    return out


def exact_grids(est, fused, poses, params: FeatureParams, chunk: int = 65536) -> np.ndarray:
    """Exact features (N, 2, s, s, s) float32: the GPIS mean of ``est`` at every voxel centre
    and the exact distance to the nearest of ``fused`` (M, 3) points, same encoding."""
    x = grid_points_W(poses, params).reshape(-1, 3)
    f = np.concatenate([est.mean(x[i : i + chunk]) for i in range(0, len(x), chunk)])
    d, _ = cKDTree(np.asarray(fused, float).reshape(-1, 3)).query(x)
    s = params.size
    grid = np.stack([encode_distance(d, params), encode_potential(f, params)])
    return grid.reshape(2, -1, s, s, s).transpose(1, 0, 2, 3, 4).astype(np.float32)


def inside_lattice(origin, spacing: float, n: int, poses, params: FeatureParams) -> np.ndarray:
    """Mask (N, s, s, s): voxel centres inside the lattice cube (where it interpolates)."""
    x = grid_points_W(poses, params) - np.asarray(origin, float).reshape(3)
    side = spacing * (n - 1)
    inside = np.all((x >= 0) & (x <= side), axis=-1)
    return inside.reshape(len(x), params.size, params.size, params.size)


def compare_grids(lattice_grid, exact_grid, inside) -> dict:
    """Per-channel error of lattice vs exact features (encoded units, 0…1): max, mean and
    99th percentile of |difference| over the voxels inside the lattice; for the voxels
    outside it the mean |exact − 0| (how far "free space" is from the exact value there)."""
    a = np.asarray(lattice_grid, np.float64)
    b = np.asarray(exact_grid, np.float64)
    inside = np.asarray(inside, bool)
    out: dict = dict(voxels=int(inside.size), fraction_outside=float(1 - inside.mean()))
    for c, name in enumerate(CHANNELS):
        err = np.abs(a[:, c] - b[:, c])
        e_in = err[inside]
        out[name] = dict(
            max_error=float(e_in.max()) if e_in.size else 0.0,
            mean_error=float(e_in.mean()) if e_in.size else 0.0,
            p99_error=float(np.percentile(e_in, 99)) if e_in.size else 0.0,
            outside_mean_exact=float(np.abs(b[:, c][~inside]).mean()) if (~inside).any() else 0.0,
        )
    return out
