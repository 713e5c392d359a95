"""Grasp candidates on an (estimated) surface mesh: surface- and skeleton-based planners (§4.2.4).

Both planners work on a triangle mesh in the world frame W (the GPIS marching-cubes mesh) and
use the kinematic ARMAR-6 hand (:class:`~vhdrake.grasping.hand.HandModel`); a third family,
footprint grasps of an object resting on the table (:mod:`vhdrake.grasping.footprint`), is
added on request:

* :func:`plan_surface` — the Simox "generic" planner: a random surface point (area-weighted,
  i.e. a random triangle), approach along its inward normal with a random roll about the
  approach axis, move in until the hand touches, close the fingers, compute ε.
* :func:`plan_skeleton` — after Vahrenkamp et al. (2018): a curve skeleton of the mesh (see
  :func:`curve_skeleton`), hand placements perpendicular to its straight segments (the fingers
  curl around the segment: the finger joint axes parallel to it) and at the skeleton's end
  points (approach along the segment, towards the object), each moved in and closed.

The planners aim the hand's grasp centre point (``hand.X_TG``) along the approach axis; the
candidate records the TCP pose (``right_tcp``). Every candidate carries the planner's own
Ferrari–Canny ε (L1, μ = 0.5 by default) computed on the mesh it was planned on.

``curve_skeleton`` is our own compact skeleton, not the mean-curvature-flow skeleton of the
paper: surface samples are sliced along the mesh's principal axis (PCA), every slice is split
into connected clusters (single linkage at ``link`` m), cluster centroids of neighbouring slices
are joined into chains, and each chain is split into straight segments by Ramer–Douglas–Peucker
simplification. It captures elongated parts (bottles, handles, boxes, the drill's grip and
barrel) and gives end points at the chain ends; it does not follow curved branches as well as a
mean-curvature skeleton.

Public API: :class:`GraspCandidate`, :class:`PlannerParams`, :func:`plan_surface`,
:func:`plan_skeleton`, :func:`plan_candidates`, :func:`curve_skeleton`, :class:`Skeleton`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vhdrake import objects
from vhdrake.core.transforms import pose_inverse
from vhdrake.grasping.footprint import FootprintParams, mesh_footprint_poses
from vhdrake.grasping.hand import ClosingResult, HandModel
from vhdrake.grasping.quality import (
    DEFAULT_MU,
    closing_epsilon,
    closing_force_closure,
    force_closure_labels,
)
from vhdrake.grasping.sdf import MeshSdf, mesh_centre
from vhdrake.grasping.skeleton import Skeleton, curve_skeleton
from vhdrake.grasping.skeleton import as_mesh as _as_mesh
from vhdrake.grasping.skeleton import as_rng as _rng
from vhdrake.grasping.support import SupportPlane

PLANNERS = ("surface", "skeleton", "footprint")
DEFAULT_PLANNERS = ("surface", "skeleton")  # footprint grasps only when asked for
ROBUST_LABELS = ("pfc", "pfc_env")  # rankings of PlannerParams.robust_label


@dataclass(frozen=True, kw_only=True)
class GraspCandidate:
    """One planned grasp.

    Fields:
        X_WT: (4, 4) TCP pose (``right_tcp``) in the world W.
        X_OT: (4, 4) TCP pose in the object frame O (see :func:`plan_candidates`).
        approach_W: (3,) unit approach direction in W (the TCP z axis).
        preshape: name of the pre-shape (a key of ``PlannerParams.preshapes``).
        preshape_tendon: (2,) its tendon closing fractions (fingers, thumb), 0 open … 1 closed.
        preshape_theta: (14,) pre-shape joint angles, rad (``HandModel.joint_names``).
        theta: (14,) joint angles after closing on the planning mesh, rad.
        planner: "surface", "skeleton" or "footprint".
        epsilon: the planner's ε (L1) on the planning mesh (0 = not in force closure).
        force_closure: force closure on the planning mesh.
        num_contacts: contacts on the planning mesh.
        robustness: the planner's P(FC) on the planning mesh (``PlannerParams.robust_pool``
            > 1), NaN otherwise.
    """

    X_WT: np.ndarray
    X_OT: np.ndarray
    approach_W: np.ndarray
    preshape: str
    preshape_tendon: np.ndarray
    preshape_theta: np.ndarray
    theta: np.ndarray
    planner: str
    epsilon: float
    force_closure: bool
    num_contacts: int
    robustness: float = float("nan")  # P(FC) on the planning mesh (robust_pool > 1), else NaN

    def __deepcopy__(self, memo):
        return self  # immutable by contract (arrays are never written)


@dataclass(kw_only=True)
class PlannerParams:
    """Candidate generation parameters (units in comments)."""

    num_candidates: int = 800  # candidates per scene (surface + skeleton together)
    skeleton_fraction: float = 0.5  # share of the candidates from the skeleton planner
    standoff: float = 0.15  # start of the approach, m beyond the aimed surface point
    max_travel: float = 0.35  # longest approach, m
    mu: float = DEFAULT_MU  # friction coefficient of the planner's ε
    # Friction-cone edges of the planner's ε: 4 (a pyramid) keeps the 6-D hull of ~14
    # soft-finger contacts at a few ms; the labels use 8 edges and no hull.
    n_edges: int = 4
    max_tries: int = 6  # sampling rounds to fill up candidates whose approach missed
    top_only: bool = False  # keep only top grasps (§4.5.6): approach · (−z_W) ≥ cos(top_angle)
    top_angle: float = 60.0  # deg
    sdf_spacing: float | None = None  # grid step of the planning mesh's SDF, m (None: auto)
    skeleton_slice: float = 0.01  # slice thickness of the skeleton, m
    skeleton_tolerance: float = 0.006  # straightness tolerance of skeleton segments, m
    end_fraction: float = 0.2  # share of skeleton candidates at skeleton end points
    # Aim points (x along the fingers, y towards the thumb side) in the TCP frame, m, drawn
    # uniformly per candidate; empty: the hand's grasp centre point ``hand.X_TG`` (a power
    # grasp, the object against the palm). (0.05, 0) aims 5 cm beyond the finger bases: the
    # object lies under the curling fingers (fingertip grasps of flat objects from above).
    aim_offsets: tuple[tuple[float, float], ...] = ()
    # Robust pool: plan robust_pool × num_candidates candidates, rate each by its P(FC) on the
    # planning mesh (robust_samples pose perturbations, the labels' noise and table, the
    # planner's μ) and keep the num_candidates most robust (ties: higher ε). 1: off.
    robust_pool: int = 1
    robust_samples: int = 8
    # The pool's ranking: "pfc" (P(FC), ties: higher ε) or "pfc_env" (P(FC_env) of the same
    # closings, ties: P(FC), then ε), the label variant that predicts a lift
    # (docs/results/label_validity.md)
    robust_label: str = "pfc"
    # Pre-shapes, name -> tendon fractions (fingers, thumb), drawn uniformly per candidate:
    # "open" (the thumb opened 45° out of the palm) and "thumb_in" (thumb tendon at 40 %:
    # the thumb lies along the fingers in front of the palm, out of the approach's way).
    preshapes: dict[str, tuple[float, float]] = field(
        default_factory=lambda: {"open": (0.0, 0.0), "thumb_in": (0.0, 0.4)}
    )
    # The footprint family (planner "footprint", grasping.footprint): added to the
    # num_candidates of the other planners, first in the list
    footprint: FootprintParams = field(default_factory=FootprintParams)

    def __post_init__(self):
        p = self.robust_pool
        if isinstance(p, bool) or not isinstance(p, int) or p < 1:
            raise ValueError(f"robust_pool: expected an integer ≥ 1, got {p!r}")
        if self.robust_label not in ROBUST_LABELS:
            raise ValueError(
                f"robust_label: expected one of {ROBUST_LABELS}, got {self.robust_label!r}"
            )


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _perpendicular(a: np.ndarray) -> np.ndarray:
    ref = np.where(np.abs(a[:, :1]) < 0.9, np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))
    return _unit(np.cross(a, ref))


def tcp_rotations(approach: np.ndarray, x_axis: np.ndarray) -> np.ndarray:
    """TCP rotations (N, 3, 3): z along ``approach``, x along ``x_axis`` made orthogonal."""
    z = _unit(np.asarray(approach, dtype=float))
    x = _unit(x_axis - np.sum(x_axis * z, axis=1, keepdims=True) * z)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=2)


def rolled_rotations(approach: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """TCP rotations (N, 3, 3) with z along ``approach`` and roll angles (rad) about it."""
    z = _unit(np.asarray(approach, dtype=float))
    e1 = _perpendicular(z)
    e2 = np.cross(z, e1)
    x = np.cos(roll)[:, None] * e1 + np.sin(roll)[:, None] * e2
    return tcp_rotations(z, x)


def aim_poses(
    hand: HandModel, R_WT: np.ndarray, target: np.ndarray, standoff: float, aim=None
) -> np.ndarray:
    """TCP poses (N, 4, 4) whose aim point lies ``standoff`` m before ``target`` (N, 3) on the
    approach axis (TCP z). ``aim``: (N, 3) aim points in the TCP frame (m); default the grasp
    centre point ``hand.X_TG``."""
    X = np.tile(np.eye(4), (len(R_WT), 1, 1))
    X[:, :3, :3] = R_WT
    g = hand.X_TG[:3, 3] if aim is None else np.asarray(aim, dtype=float)
    gcp = target - standoff * R_WT[:, :, 2]
    X[:, :3, 3] = gcp - np.einsum("nij,nj->ni", R_WT, np.broadcast_to(g, (len(R_WT), 3)))
    return X


def _aim_points(hand: HandModel, params: PlannerParams, m: int, rng) -> np.ndarray | None:
    """Aim points (m, 3) in the TCP frame drawn from ``params.aim_offsets`` (None: GCP)."""
    if not params.aim_offsets:
        return None
    offs = np.asarray(params.aim_offsets, dtype=float).reshape(-1, 2)
    k = rng.integers(0, len(offs), m)
    return np.column_stack([offs[k], np.zeros(m)])


def _close_and_rate(hand, sdf, X, pre, params, planner, support=None, limit=None):
    """Closes the hands X (N, 4, 4) with pre-shapes ``pre`` (N,) and rates the first ``limit``
    (None: all) that made contact, in order. Returns those candidates' dicts and how many of
    the N made contact."""
    names = list(params.preshapes)
    tendon = np.array([params.preshapes[k] for k in names], dtype=float)[pre]
    res = hand.close(
        sdf, X, advance=True, max_travel=params.max_travel, preshape=tendon, support=support
    )
    touched = np.flatnonzero(res.valid & (res.num_contacts > 0))
    idx = touched[:limit]
    eps, fc = _rate_closings(res, idx, sdf, params)
    out = [
        dict(
            X_WT=res.X_OT[i],
            theta=res.theta[i],
            planner=planner,
            epsilon=float(eps[i]),
            force_closure=bool(fc[i]),
            num_contacts=int(res.num_contacts[i]),
            preshape=names[pre[i]],
            preshape_tendon=tendon[i],
        )
        for i in idx
    ]
    return out, len(touched)


def _rate_closings(res: ClosingResult, idx, sdf, params) -> tuple[np.ndarray, np.ndarray]:
    """ε (L1) and force closure (N,) of the closings ``idx`` of ``res``; 0, False elsewhere."""
    eps = np.zeros(len(res.X_OT))
    fc = np.zeros(len(res.X_OT), dtype=bool)
    if len(idx):
        sub = _subset(res, idx)
        eps[idx] = closing_epsilon(sub, sdf, params.mu, params.n_edges)
        fc[idx] = closing_force_closure(sub, sdf, params.mu, params.n_edges)
    return eps, fc


def _subset(res: ClosingResult, idx: np.ndarray) -> ClosingResult:
    return ClosingResult(
        X_OP=res.X_OP[idx],
        X_OT=res.X_OT[idx],
        travel=res.travel[idx],
        theta=res.theta[idx],
        points=res.points[idx],
        normals=res.normals[idx],
        mask=res.mask[idx],
        links=res.links,
        valid=res.valid[idx],
    )


def _top_ok(R: np.ndarray, params: PlannerParams) -> np.ndarray:
    if not params.top_only:
        return np.ones(len(R), dtype=bool)
    return -R[:, 2, 2] >= np.cos(np.radians(params.top_angle))


def _fill(n: int, propose, hand, sdf, params, planner, rng, support=None) -> list[dict]:
    """Proposes, closes and rates hands until ``n`` made contact (at most ``max_tries``
    rounds, each one sized by the share of proposals that survived the previous round)."""
    out: list[dict] = []
    ratio = 1.3
    for _ in range(params.max_tries):
        need = n - len(out)
        if need <= 0:
            break
        m = int(min(np.ceil(need * ratio) + 4, 50 * n + 4))
        X = propose(m)
        if len(X) == 0:
            continue
        pre = rng.integers(0, len(params.preshapes), len(X))
        rated, touched = _close_and_rate(hand, sdf, X, pre, params, planner, support, need)
        out += rated
        ratio = 1.2 * m / max(touched, 1)
    return out[:n]


def plan_surface(
    mesh,
    n: int,
    hand: HandModel | None = None,
    params: PlannerParams | None = None,
    rng=None,
    sdf: MeshSdf | None = None,
    support: SupportPlane | None = None,
) -> list[dict]:
    """Surface-based candidates on ``mesh`` (W). Returns up to ``n`` dicts with ``X_WT``,
    ``theta``, ``planner``, ``epsilon``, ``force_closure``, ``num_contacts``. ``support``: the
    table in W (an obstacle for the hand; None: none)."""
    mesh = _as_mesh(mesh)
    hand = hand or HandModel()
    params = params or PlannerParams()
    rng = _rng(rng)
    sdf = sdf or MeshSdf.from_mesh(mesh, spacing=params.sdf_spacing)

    def propose(m):
        p, nrm = objects.sample_surface(mesh, m, rng)
        R = rolled_rotations(-nrm, rng.uniform(0, 2 * np.pi, m))
        keep = _top_ok(R, params)
        aim = _aim_points(hand, params, m, rng)
        aim = None if aim is None else aim[keep]
        return aim_poses(hand, R[keep], p[keep], params.standoff, aim)

    return _fill(n, propose, hand, sdf, params, "surface", rng, support)


def plan_skeleton(
    mesh,
    n: int,
    hand: HandModel | None = None,
    params: PlannerParams | None = None,
    rng=None,
    sdf: MeshSdf | None = None,
    skeleton: Skeleton | None = None,
    support: SupportPlane | None = None,
) -> list[dict]:
    """Skeleton-based candidates on ``mesh`` (W): perpendicular to straight skeleton segments
    (finger joint axes, TCP y, along the segment) and at the skeleton's end points (approach
    along the segment into the object, random roll). Same return value as ``plan_surface``;
    empty when the mesh has no skeleton segment."""
    mesh = _as_mesh(mesh)
    hand = hand or HandModel()
    params = params or PlannerParams()
    rng = _rng(rng)
    sdf = sdf or MeshSdf.from_mesh(mesh, spacing=params.sdf_spacing)
    sk = skeleton or curve_skeleton(mesh, params.skeleton_slice, params.skeleton_tolerance, rng=rng)
    if len(sk.segments) == 0:
        return []
    a, b = sk.nodes[sk.segments[:, 0]], sk.nodes[sk.segments[:, 1]]
    length = np.linalg.norm(b - a, axis=1)
    w = length / length.sum()

    def propose(m):
        m_end = int(round(params.end_fraction * m)) if len(sk.ends) else 0
        m_seg = m - m_end
        k = rng.choice(len(w), size=m_seg, p=w)
        t = rng.uniform(0.0, 1.0, m_seg)
        target = a[k] + t[:, None] * (b[k] - a[k])
        u = _unit(b[k] - a[k])
        e1 = _perpendicular(u)
        e2 = np.cross(u, e1)
        phi = rng.uniform(0, 2 * np.pi, m_seg)
        approach = np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2
        sign = rng.choice([-1.0, 1.0], size=m_seg)[:, None]
        # TCP y along ±u: the finger joint axes (palm z = TCP y) parallel to the segment.
        R_seg = tcp_rotations(approach, np.cross(sign * u, approach))
        targets, Rs = [target], [R_seg]
        if m_end:
            e = rng.integers(0, len(sk.ends), m_end)
            targets.append(sk.nodes[sk.ends[e]])
            Rs.append(rolled_rotations(-sk.end_directions[e], rng.uniform(0, 2 * np.pi, m_end)))
        target, R = np.vstack(targets), np.concatenate(Rs)
        # Aim at the skeleton point from outside the mesh: start beyond the object's extent.
        reach = float(np.max(np.linalg.norm(mesh.vertices - target.mean(0), axis=1)))
        keep = _top_ok(R, params)
        aim = _aim_points(hand, params, len(R), rng)
        aim = None if aim is None else aim[keep]
        return aim_poses(hand, R[keep], target[keep], params.standoff + reach, aim)

    return _fill(n, propose, hand, sdf, params, "skeleton", rng, support)


def plan_candidates(
    mesh,
    params: PlannerParams | None = None,
    hand: HandModel | None = None,
    rng=None,
    X_WO=None,
    planners: tuple[str, ...] = DEFAULT_PLANNERS,
    support: SupportPlane | None = None,
) -> list[GraspCandidate]:
    """Candidates from the surface and skeleton planners on ``mesh`` (W):
    ``params.num_candidates`` in all, ``params.skeleton_fraction`` of them skeleton-based (the
    surface planner fills up when the skeleton planner finds fewer). With ``"footprint"`` in
    ``planners`` the footprint family (:func:`~vhdrake.grasping.footprint.footprint_poses`,
    ``params.footprint``; it needs the ``support``) comes first, in its preference order, at its
    own poses (not moved in: ε and ``theta`` are those of the hand closed there after backing
    out of any penetration), in addition to the others (``planners=("footprint",)``: only it).

    ``X_WO`` (4, 4): the object frame O for ``GraspCandidate.X_OT``; default: the mesh's centre
    (:func:`~vhdrake.grasping.sdf.mesh_centre`) with the axes of W (an unknown object has no
    other frame). ``support``: the table in W (:class:`SupportPlane`), which the hand must not
    enter; None: planned without a table."""
    mesh = _as_mesh(mesh)
    params = params or PlannerParams()
    if params.num_candidates < 0:
        raise ValueError(f"num_candidates: expected ≥ 0, got {params.num_candidates}")
    unknown = set(planners) - set(PLANNERS)
    if unknown or not planners:
        raise ValueError(f"planners: expected a non-empty subset of {PLANNERS}, got {planners}")
    hand = hand or HandModel()
    rng = _rng(rng)
    if X_WO is None:
        X_WO = np.eye(4)
        X_WO[:3, 3] = mesh_centre(mesh)
    X_WO = np.asarray(X_WO, dtype=float)
    if X_WO.shape != (4, 4) or not np.all(np.isfinite(X_WO)):
        raise ValueError(f"X_WO: expected a finite (4, 4) pose, got shape {X_WO.shape}")
    sdf = MeshSdf.from_mesh(mesh, spacing=params.sdf_spacing)
    n = params.num_candidates
    pool = n * params.robust_pool
    rated: list[dict] = []
    if "footprint" in planners:
        if support is None:
            raise ValueError("planners: the footprint planner needs the support plane")
        footprint = _plan_footprint(mesh, hand, params, sdf, support)
    else:
        footprint = []
    others = tuple(x for x in planners if x != "footprint")
    if "skeleton" in planners:
        n_sk = pool if others == ("skeleton",) else int(round(params.skeleton_fraction * pool))
        rated += plan_skeleton(mesh, n_sk, hand, params, rng, sdf, support=support)
    if "surface" in planners:
        rated += plan_surface(mesh, pool - len(rated), hand, params, rng, sdf, support=support)
    robust = np.full(len(rated), np.nan)
    if params.robust_pool > 1 and rated:
        rated, robust = _most_robust(rated, n, hand, sdf, params, rng, support)
    rated = footprint + rated
    robust = np.concatenate([np.full(len(footprint), np.nan), robust])
    X_OW = pose_inverse(X_WO)
    if not params.preshapes:
        raise ValueError("preshapes: expected at least one pre-shape")
    return [
        GraspCandidate(
            X_WT=r["X_WT"],
            X_OT=X_OW @ r["X_WT"],
            approach_W=r["X_WT"][:3, 2].copy(),
            preshape=r["preshape"],
            preshape_tendon=r["preshape_tendon"],
            preshape_theta=hand.preshape_theta(r["preshape_tendon"])[0],
            theta=r["theta"],
            planner=r["planner"],
            epsilon=r["epsilon"],
            force_closure=r["force_closure"],
            num_contacts=r["num_contacts"],
            robustness=float(rob),
        )
        for r, rob in zip(rated, robust, strict=True)
    ]


def _plan_footprint(mesh, hand, params, sdf, support) -> list[dict]:
    """The footprint family on ``mesh`` (:func:`~vhdrake.grasping.footprint.
    mesh_footprint_poses`: the planner's generator is not drawn from) as candidate dicts
    (``params.footprint.preshape``, their own poses; ε of the closing there)."""
    name = params.footprint.preshape
    if name not in params.preshapes:
        raise ValueError(
            f"footprint.preshape: expected one of the pre-shapes {list(params.preshapes)}, "
            f"got {name!r}"
        )
    X = mesh_footprint_poses(mesh, support, params.footprint)
    if len(X) == 0:
        return []
    tendon = np.asarray(params.preshapes[name], dtype=float)
    res = hand.close(sdf, X, advance=False, preshape=tendon, support=support)
    eps, fc = _rate_closings(res, np.flatnonzero(res.valid & (res.num_contacts > 0)), sdf, params)
    return [
        dict(
            X_WT=X[i],
            theta=res.theta[i],
            planner="footprint",
            epsilon=float(eps[i]),
            force_closure=bool(fc[i]),
            num_contacts=int(res.num_contacts[i]),
            preshape=name,
            preshape_tendon=tendon.copy(),
        )
        for i in range(len(X))
    ]


def _most_robust(rated, n, hand, sdf, params, rng, support):
    """The ``n`` of ``rated`` ranked highest by ``params.robust_label`` on the planning mesh
    (P(FC), ties: higher ε; or P(FC_env), ties: P(FC), then ε), in their planned order, and
    their P(FC)s."""
    X = np.stack([r["X_WT"] for r in rated])
    pre = np.stack([r["preshape_tendon"] for r in rated])
    pfc, pfc_env = force_closure_labels(
        hand, sdf, X, params.robust_samples, rng=rng, mu=params.mu, preshape=pre, support=support
    )
    eps = np.array([r["epsilon"] for r in rated])
    keys = (-eps, -pfc) if params.robust_label == "pfc" else (-eps, -pfc, -pfc_env)
    keep = np.sort(np.lexsort(keys)[:n])
    return [rated[i] for i in keep], pfc[keep]


def candidate_preshapes(candidates: list[GraspCandidate]) -> np.ndarray:
    """Pre-shape tendon fractions (N, 2) of candidates (for ``force_closure_probabilities``)."""
    if not candidates:
        return np.zeros((0, 2))
    return np.stack([c.preshape_tendon for c in candidates])


def candidate_poses(candidates: list[GraspCandidate], frame: str = "W") -> np.ndarray:
    """TCP poses (N, 4, 4) of candidates in W (``frame="W"``) or O (``"O"``)."""
    if frame not in ("W", "O"):
        raise ValueError(f"frame: expected 'W' or 'O', got {frame!r}")
    if not candidates:
        return np.zeros((0, 4, 4))
    return np.stack([c.X_WT if frame == "W" else c.X_OT for c in candidates])
