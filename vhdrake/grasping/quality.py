"""Grasp quality: force closure, Ferrari–Canny ε (L1), and P(FC) under pose noise (§4.3.2).

Contacts are points ``p`` on the object with outward unit normals ``n`` (object frame O, m).
Each contact gets a friction cone linearised by ``n_edges`` unit-normal-force edges
``f_j = −n + μ (cos φ_j t₁ + sin φ_j t₂)`` (the force a finger applies, pointing into the object)
and the primitive wrenches ``w_j = [f_j; ((p − c) × f_j ± γ n) / ρ]`` about a reference point
``c`` (the object's centre) with torque scale ``ρ`` (the object's radius about ``c``), so that ε
has the unit of a force and does not change when the object and contacts move together. The
``± γ n`` terms model soft fingers (torsional friction ``|τ_n| ≤ γ f_n``, ``γ = torsion``,
default 5 mm: the ARMAR-6 finger pads are soft); ``torsion=0`` gives hard point contacts, with
which two contacts are never in force closure.

* :func:`force_closure` — the origin lies strictly inside the convex hull of the primitive
  wrenches ⇔ rank W = 6 and some strictly positive combination of them is zero. We test the
  latter as a non-negative least-squares problem, ``min ‖W (1 + λ)‖ s.t. λ ≥ 0`` (zero residual
  ⇔ a combination with all weights ≥ 1 vanishes), ~50 µs per grasp — no hull per perturbation.
* :func:`epsilon_l1` — Ferrari–Canny ε with L1 (sum of normal forces ≤ 1): the distance from
  the origin to the nearest facet of ``conv(W)`` (``scipy.spatial.ConvexHull``, 6-D), 0 when not
  in force closure. The hull is built without Qhull's facet merging (option ``Q0``), ~3× faster
  on the planner's wrench sets and equal to the merged hull's ε within 1e-12 relative; where
  Qhull reports a precision error without merging, the merged hull is built instead.
* :func:`force_closure_probability` / :func:`force_closure_probabilities` — Weisz & Allen
  (2012): perturb the grasp pose (Gaussian position noise ``sigma_pos`` m per axis, rotation
  noise ``sigma_rot`` rad per axis as a rotation vector about the TCP), move the pre-shaped hand
  in along its approach until it touches (≤ ``approach_travel`` = 2 cm, as the execution stops
  on contact, §4.2.6), close it on the ground-truth mesh and average the force-closure
  outcomes. All perturbations of all candidates are closed in one vectorised call. The noise
  levels are ours (the thesis gives none): 5 mm and 0.05 rad per axis by default.
* :func:`enveloping` and :func:`force_closure_labels` — the label variant P(FC_env): force closure
  with at least one contact on the palm or a proximal or medial segment. An underactuated
  finger touching only with its distal segment is not in equilibrium (the tendon keeps turning
  the proximal joints, so the tip slides and the object is ejected: Birglen, Laliberté and
  Gosselin, *Underactuated Robotic Hands*, 2008); with the simulated ARMAR-6 hand such grasps
  lift far less often (``apps/bench_label_validity.py``).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import nnls
from scipy.spatial import ConvexHull, QhullError

from vhdrake.core.rotations import rotation_from_vector
from vhdrake.grasping.hand import ClosingResult, HandModel
from vhdrake.grasping.sdf import MeshSdf

DEFAULT_MU = 0.5
DEFAULT_EDGES = 8
DEFAULT_SIGMA_POS = 0.005  # m, per axis
DEFAULT_SIGMA_ROT = 0.05  # rad, per axis (≈ 2.9°)
# Soft-finger torsional friction: |τ_n| ≤ TORSION · f_n (m). The finger pads are soft; with
# 0 (hard point contacts) two contacts can never resist a spin about the line through them.
DEFAULT_TORSION = 0.005


def _contacts(points, normals) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(points, dtype=float)
    n = np.asarray(normals, dtype=float)
    if p.ndim == 1 and p.size == 3:
        p, n = p[None], n.reshape(1, -1)
    if p.ndim != 2 or p.shape[1] != 3 or n.shape != p.shape:
        raise ValueError(
            f"contacts: expected points and normals of equal shape (k, 3), got {p.shape} and "
            f"{n.shape}"
        )
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(n))):
        raise ValueError("contacts: points and normals must be finite (no NaN)")
    norm = np.linalg.norm(n, axis=1)
    if np.any(norm < 1e-9):
        raise ValueError("contacts: normals must be non-zero (outward unit normals)")
    return p, n / norm[:, None]


def _tangents(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.where(np.abs(n[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    t1 = np.cross(n, a)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, np.cross(n, t1)


def contact_wrenches(
    points,
    normals,
    center,
    mu: float = DEFAULT_MU,
    n_edges: int = DEFAULT_EDGES,
    torque_scale: float = 1.0,
    torsion: float = DEFAULT_TORSION,
) -> np.ndarray:
    """Primitive wrenches (k·n_edges·t, 6) of k frictional contacts (see module); soft-finger
    contacts (t = 2: each cone edge with ± torsional moment ``torsion · n`` about the
    normal) when ``torsion`` > 0, hard point contacts (t = 1) when it is 0.

    Args:
        points, normals: (k, 3) contact points (m) and outward normals on the object, frame O.
        center: (3,) torque reference point in O, m.
        mu: Coulomb friction coefficient (≥ 0).
        n_edges: edges of the linearised friction cone (≥ 3).
        torque_scale: ρ in m; torques are divided by it.
        torsion: torsional friction coefficient in m (≥ 0).
    """
    p, n = _contacts(points, normals)
    if not (np.isfinite(mu) and mu >= 0):
        raise ValueError(f"mu: expected a friction coefficient ≥ 0, got {mu}")
    if n_edges < 3:
        raise ValueError(f"n_edges: expected at least 3 friction-cone edges, got {n_edges}")
    if not (np.isfinite(torque_scale) and torque_scale > 0):
        raise ValueError(f"torque_scale: expected a length > 0 in m, got {torque_scale}")
    c = np.asarray(center, dtype=float).reshape(3)
    t1, t2 = _tangents(n)
    phi = 2 * np.pi * np.arange(n_edges) / n_edges
    f = -n[:, None, :] + mu * (
        np.cos(phi)[None, :, None] * t1[:, None, :] + np.sin(phi)[None, :, None] * t2[:, None, :]
    )
    if not (np.isfinite(torsion) and torsion >= 0):
        raise ValueError(f"torsion: expected a torsional friction coefficient ≥ 0 m, got {torsion}")
    tau = np.cross((p - c)[:, None, :], f)
    if torsion > 0:
        spin = torsion * n[:, None, :]
        f = np.concatenate([f, f], axis=1)
        tau = np.concatenate([tau + spin, tau - spin], axis=1)
    return np.concatenate([f, tau / torque_scale], axis=2).reshape(-1, 6)


def _wrenches_fc(W: np.ndarray, rank_tol: float = 1e-6, residual_tol: float = 1e-9) -> bool:
    """Origin strictly inside conv(rows of W)? (rank 6 and a positive null combination)."""
    if len(W) < 7:
        return False
    s = np.linalg.svd(W, compute_uv=False)
    if s[-1] < rank_tol * s[0]:
        return False
    A = W.T  # (6, m)
    b = -A.sum(axis=1)
    _, r = nnls(A, b, maxiter=50 * A.shape[1])
    return bool(r <= residual_tol * max(1.0, float(np.linalg.norm(b))))


def force_closure(
    points,
    normals,
    center,
    mu: float = DEFAULT_MU,
    n_edges: int = DEFAULT_EDGES,
    torque_scale: float = 1.0,
    torsion: float = DEFAULT_TORSION,
) -> bool:
    """True if the contacts (k, 3) with outward normals are in force closure (see module).

    An empty contact set is not in force closure (returns False)."""
    if np.asarray(points).size == 0:
        return False
    W = contact_wrenches(points, normals, center, mu, n_edges, torque_scale, torsion)
    return _wrenches_fc(W)


def epsilon_l1(
    points,
    normals,
    center,
    mu: float = DEFAULT_MU,
    n_edges: int = DEFAULT_EDGES,
    torque_scale: float = 1.0,
    torsion: float = DEFAULT_TORSION,
) -> float:
    """Ferrari–Canny ε (L1 grasp wrench space, unit normal forces), ≥ 0; 0 without closure."""
    if np.asarray(points).size == 0:
        return 0.0
    W = contact_wrenches(points, normals, center, mu, n_edges, torque_scale, torsion)
    if not _wrenches_fc(W):
        return 0.0
    hull = _convex_hull(W)
    if hull is None:
        return 0.0
    offsets = hull.equations[:, -1]  # n·x + d ≤ 0 inside, |n| = 1: distance of 0 is −d
    return float(max(0.0, np.min(-offsets)))


def _convex_hull(W: np.ndarray) -> ConvexHull | None:
    """conv(W) without facet merging (``Q0``), merged where that meets a precision error
    (Qhull's defaults); None when neither can be built (W is flat)."""
    for options in ("Q0", None):
        try:
            return ConvexHull(W, qhull_options=options)
        except QhullError:
            continue
    return None


def perturb_poses(X_OG, n_samples: int, sigma_pos: float, sigma_rot: float, rng) -> np.ndarray:
    """Perturbed TCP poses (N, n_samples, 4, 4): position + N(0, σ_pos² I) in O, orientation
    rotated by a rotation vector ~ N(0, σ_rot² I) about the TCP (expressed in O)."""
    X = np.asarray(X_OG, dtype=float)
    X = X[None] if X.shape == (4, 4) else X
    N = len(X)
    dp = rng.normal(0.0, sigma_pos, size=(N, n_samples, 3))
    w = rng.normal(0.0, sigma_rot, size=(N * n_samples, 3))
    dR = rotation_from_vector(w).reshape(N, n_samples, 3, 3)
    out = np.broadcast_to(X[:, None], (N, n_samples, 4, 4)).copy()
    out[..., :3, :3] = dR @ X[:, None, :3, :3]
    out[..., :3, 3] += dp
    return out


def _as_sdf(mesh) -> MeshSdf:
    return mesh if isinstance(mesh, MeshSdf) else MeshSdf.from_mesh(mesh)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


def batch_wrenches(
    points: np.ndarray,
    normals: np.ndarray,
    mask: np.ndarray,
    center,
    mu: float = DEFAULT_MU,
    n_edges: int = DEFAULT_EDGES,
    torque_scale: float = 1.0,
    torsion: float = DEFAULT_TORSION,
) -> np.ndarray:
    """Primitive wrenches (B, C·n_edges·t, 6) of B contact sets (B, C, 3) at once; slots with
    ``mask`` False give zero wrenches (which change neither the rank nor the closure test)."""
    n = normals / np.maximum(np.linalg.norm(normals, axis=-1, keepdims=True), 1e-12)
    a = np.where(np.abs(n[..., :1]) < 0.9, np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))
    t1 = _cross(n, a)
    t1 /= np.maximum(np.linalg.norm(t1, axis=-1, keepdims=True), 1e-12)
    t2 = _cross(n, t1)
    phi = 2 * np.pi * np.arange(n_edges) / n_edges
    cph, sph = np.cos(phi)[:, None], np.sin(phi)[:, None]
    f = -n[..., None, :] + mu * (cph * t1[..., None, :] + sph * t2[..., None, :])  # (B,C,m,3)
    r = (points - np.asarray(center, dtype=float))[..., None, :]
    tau = _cross(np.broadcast_to(r, f.shape), f)
    if torsion > 0:
        spin = torsion * n[..., None, :]
        f = np.concatenate([f, f], axis=-2)
        tau = np.concatenate([tau + spin, tau - spin], axis=-2)
    W = np.concatenate([f, tau / torque_scale], axis=-1) * mask[..., None, None]
    return W.reshape(len(points), -1, 6)


def enveloping(result: ClosingResult) -> np.ndarray:
    """(B,) whether each closed hand touches the object with the palm or a proximal or
    medial segment, not only with distal segments (``ClosingResult.distal``)."""
    return np.any(result.mask & result.valid[:, None] & ~result.distal[None, :], axis=1)


def closing_force_closure(
    result: ClosingResult,
    sdf: MeshSdf,
    mu: float = DEFAULT_MU,
    n_edges: int = DEFAULT_EDGES,
    torsion: float = DEFAULT_TORSION,
) -> np.ndarray:
    """(B,) force-closure flags of closed hands on ``sdf``'s mesh (torques about its centre)."""
    mask = result.mask & result.valid[:, None]
    out = np.zeros(len(mask), dtype=bool)
    cand = np.flatnonzero(mask.sum(axis=1) >= 2)
    if len(cand) == 0:
        return out
    W = batch_wrenches(
        result.points[cand],
        result.normals[cand],
        mask[cand],
        sdf.centre,
        mu,
        n_edges,
        sdf.radius,
        torsion,
    )
    sv = np.linalg.svd(W, compute_uv=False)  # (H, 6)
    full = sv[:, -1] >= 1e-6 * sv[:, 0]
    for h in np.flatnonzero(full):
        A = W[h][mask[cand[h]].repeat(W.shape[1] // mask.shape[1])].T
        b = -A.sum(axis=1)
        _, res = nnls(A, b, maxiter=50 * A.shape[1])
        out[cand[h]] = res <= 1e-9 * max(1.0, float(np.linalg.norm(b)))
    return out


def closing_epsilon(
    result: ClosingResult, sdf: MeshSdf, mu: float = DEFAULT_MU, n_edges: int = DEFAULT_EDGES
) -> np.ndarray:
    """(B,) ε (L1) of closed hands on ``sdf``'s mesh."""
    out = np.zeros(len(result.mask))
    for b in range(len(out)):
        p, n = result.contacts(b)
        if len(p) >= 2:
            out[b] = epsilon_l1(p, n, sdf.centre, mu, n_edges, sdf.radius)
    return out


def force_closure_labels(
    hand: HandModel,
    mesh,
    X_OG,
    n_samples: int = 16,
    sigma_pos: float = DEFAULT_SIGMA_POS,
    sigma_rot: float = DEFAULT_SIGMA_ROT,
    rng=None,
    mu: float = DEFAULT_MU,
    n_edges: int = DEFAULT_EDGES,
    chunk: int = 512,
    approach_travel: float = 0.02,
    preshape=None,
    support=None,
) -> tuple[np.ndarray, np.ndarray]:
    """(P(FC), P(FC_env)) of N grasps X_OG (N, 4, 4) (TCP in the mesh frame O), each (N,) in
    [0, 1], from the same perturbed closings: one vectorised closing of all N·n_samples
    perturbed hands (in chunks of ``chunk`` hands). P(FC_env) counts a closing only when it
    is in force closure and :func:`enveloping` (the palm or a proximal or medial segment
    touches): the label variant for underactuated fingers, which cannot hold an object by
    their distal segments alone (docs/results/label_validity.md).

    ``mesh``: the ground truth as ``trimesh.Trimesh``, ``ObjectModel`` or a prebuilt
    :class:`MeshSdf` (build it once per object and reuse it: that is the expensive part).
    Each perturbed hand starts at its perturbed pose, moves in along its approach axis until
    it touches (at most ``approach_travel`` m; backs out if it starts in collision), as the
    execution does (§4.2.6), then closes. ``preshape``: tendon fractions (fingers, thumb) of
    the grasps, (2,) or (N, 2), None = open. ``support``: the table
    (:class:`~vhdrake.grasping.support.SupportPlane` in the mesh frame O), an obstacle the
    perturbed hands back out of and stop on; None: no table."""
    X = np.asarray(X_OG, dtype=float)
    X = X[None] if X.shape == (4, 4) else X
    if X.ndim != 3 or X.shape[1:] != (4, 4) or not np.all(np.isfinite(X)):
        raise ValueError(f"X_OG: expected finite (N, 4, 4) grasp poses, got shape {X.shape}")
    if not (isinstance(n_samples, int | np.integer) and n_samples >= 1):
        raise ValueError(f"n_samples: expected an integer ≥ 1, got {n_samples!r}")
    if not (sigma_pos >= 0 and sigma_rot >= 0 and np.isfinite(sigma_pos + sigma_rot)):
        raise ValueError(f"sigma_pos, sigma_rot: expected ≥ 0, got {sigma_pos}, {sigma_rot}")
    if rng is None:
        rng = np.random.default_rng(0)
    elif isinstance(rng, int | np.integer):
        rng = np.random.default_rng(int(rng))
    sdf = _as_sdf(mesh)
    P = perturb_poses(X, int(n_samples), sigma_pos, sigma_rot, rng).reshape(-1, 4, 4)
    pre = None
    if preshape is not None:
        pre = np.broadcast_to(np.asarray(preshape, dtype=float), (len(X), 2))
        pre = np.repeat(pre, n_samples, axis=0)
    fc = np.zeros(len(P), dtype=bool)
    env = np.zeros(len(P), dtype=bool)
    for s in range(0, len(P), chunk):
        res = hand.close(
            sdf,
            P[s : s + chunk],
            advance=approach_travel > 0,
            max_travel=approach_travel,
            preshape=None if pre is None else pre[s : s + chunk],
            support=support,
        )
        fc[s : s + chunk] = closing_force_closure(res, sdf, mu, n_edges)
        env[s : s + chunk] = enveloping(res)
    shape = (len(X), n_samples)
    return fc.reshape(shape).mean(axis=1), (fc & env).reshape(shape).mean(axis=1)


def force_closure_probabilities(hand: HandModel, mesh, X_OG, *args, **kwargs) -> np.ndarray:
    """P(FC) of N grasps X_OG (N, 4, 4), (N,) in [0, 1]: the first label of
    :func:`force_closure_labels` (same arguments, same perturbations drawn from ``rng``)."""
    return force_closure_labels(hand, mesh, X_OG, *args, **kwargs)[0]


def force_closure_probability(
    hand: HandModel,
    mesh,
    X_OG,
    n_samples: int = 16,
    sigma_pos: float = DEFAULT_SIGMA_POS,
    sigma_rot: float = DEFAULT_SIGMA_ROT,
    rng=None,
    mu: float = DEFAULT_MU,
    preshape=None,
) -> float:
    """P(FC) of one grasp (TCP pose X_OG (4, 4) in the frame of ``mesh``), Weisz & Allen;
    see :func:`force_closure_probabilities`."""
    X = np.asarray(X_OG, dtype=float)
    if X.shape != (4, 4):
        raise ValueError(f"X_OG: expected one (4, 4) TCP pose, got shape {X.shape}")
    return float(
        force_closure_probabilities(
            hand, mesh, X, n_samples, sigma_pos, sigma_rot, rng, mu, preshape=preshape
        )[0]
    )
