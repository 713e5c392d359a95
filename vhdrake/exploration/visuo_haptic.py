"""Stage S2 on a seen object (thesis §4.2.2): where to touch after the camera, and the fast
geometric execution of those touches for data generation.

The exploration of chapter 3 is initialised with the S1 cloud: visual points count as
observations (Ψ1 is low near them, their normals enter the candidate rules), so IGEF's next
touch lies on the unseen back of the object. Targets come from the same RATEANDSELECTTARGET as
the fingertip exploration (:func:`vhdrake.exploration.choose_touch`); a touch is a straight
approach along the target's inward estimated normal from a pre-touch point ``standoff`` out.
Two executions share this plan: the dynamic one on the ARMAR-6 station (the arm moves the hand,
the wrist F/T sensor feels the touch) and :func:`explore_geometric` below, which sweeps a
sphere against the ground-truth mesh (:func:`vhdrake.exploration.geometric_touch.geometric_touch`).

Beyond the thesis (each switchable in :class:`TouchPlanParams`): with the camera's depth image
(a :class:`~vhdrake.perception.free_space.DepthView`) targets on estimate sheets the camera saw
as empty are skipped; a missed touch's path is outside evidence for the next fit; a missed
target stays taboo; flat objects, whose unseen side lies within 2 cm of the seen top, keep
targets at least ``fallback_gap`` from every observation.

All positions in the world frame W, metres; normals are outward unit vectors.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform

from vhdrake.core.contact import Contact, contacts_to_arrays
from vhdrake.core.rotations import align_z
from vhdrake.exploration.candidates import (
    CandidateRules,
    TouchChoice,
    choose_touch,
    informative_candidates,
)
from vhdrake.exploration.geometric_touch import sweep_spheres, swept_centres
from vhdrake.exploration.rating import IgefParams, check_strategy
from vhdrake.perception.free_space import DepthView
from vhdrake.surface.estimate import GpisEstimate, GpisParams, estimate_surface


@dataclass(frozen=True, kw_only=True)
class TouchPlanParams:
    """Touch planning after the visual view (units in comments)."""

    strategy: str = "igef"  # "igef" (the thesis), "gpv" or "rnd"
    # σ1 = μ3 = 3 cm: the tuning bench_fusion was measured with. The fingertip exploration's
    # defaults (IgefParams, tuned on touch-only exploration) have not been rerun for S2.
    igef: IgefParams = field(default_factory=lambda: IgefParams(sigma1=0.03, mu3=0.03))
    rules: CandidateRules = field(default_factory=CandidateRules)
    candidate_spacing: float = 0.005  # marching-cubes grid of the candidates, m
    padding: float = 0.05  # candidate box: observations' box grown by this, m
    standoff: float = 0.08  # pre-touch point this far out along the estimated normal, m
    max_travel: float = 0.16  # give up a touch after this path from the pre-touch point, m
    miss_distance: float = 0.02  # a touch this far from its target is a miss (Δm), m
    min_novelty: float = 0.01  # a contact this close to an observation is not a new touch, m
    # Targets at least this far above the support plane, m (1 cm: the 5 mm fingertip clears
    # the table; flat objects keep a band of unseen side to touch. The station's supervisor,
    # whose hand needs more clearance, keeps 1.5 cm).
    table_margin: float = 0.01
    # With the camera position known: candidates whose outward normal faces it with a cosine
    # above this lie on the seen side (the camera saw no surface there, or saw it already);
    # skipped. None: off.
    max_view_cos: float | None = 0.1
    # With a depth view (plan_touch's ``view``): candidates the camera saw as empty — more than
    # this in front of the depth measured along their pixel's ray — are skipped: the estimate
    # has a sheet there that cannot exist, and a touch aimed at it finds nothing. None: off.
    free_margin: float | None = 0.01
    # explore_geometric: a touch that missed (touched nothing, or landed more than
    # miss_distance from its target) proves its path empty; the fingertip centres along it
    # (every free_path_spacing) enter the next fit as outside evidence, touch_radius outside.
    learn_from_misses: bool = True
    # When no acceptable candidate is informative (Ψ1 ≥ rules.min_psi1 — on a flat object all
    # of the unseen side lies within 2 cm of the seen top), take those at least this far from
    # every observation instead (a touch closer than min_novelty adds nothing). None: stop.
    fallback_gap: float | None = 0.015
    # Candidates within rules.taboo_radius of a missed target are never offered again (the
    # fingertip exploration's rule lifts the taboo when every candidate is taboo, and S2 then
    # repeats the same miss). False: that rule only.
    hard_taboo: bool = True
    # explore_geometric with a depth view: when no target is left, the estimate's surface
    # that the camera saw as empty (one point per cm, at half its free_radius) enters the fit as
    # outside evidence and planning is repeated (at most twice). False: stop there.
    view_teaches: bool = False
    free_path_spacing: float = 0.01  # m
    touch_radius: float = 0.005  # radius of the touching part (sphere), m
    max_plans: int = 6  # best-rated candidates offered to accept_plan before giving up

    def __post_init__(self):
        check_strategy(self.strategy)
        for name in (
            "candidate_spacing",
            "padding",
            "standoff",
            "max_travel",
            "miss_distance",
            "min_novelty",
            "touch_radius",
            "free_path_spacing",
        ):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"TouchPlanParams.{name}: expected a positive number, got {v!r}")
        if self.free_margin is not None and not (
            np.isfinite(self.free_margin) and self.free_margin >= 0
        ):
            raise ValueError(
                f"TouchPlanParams.free_margin: expected None or a length ≥ 0 in m, got "
                f"{self.free_margin!r}"
            )
        if self.fallback_gap is not None and not (
            np.isfinite(self.fallback_gap) and self.fallback_gap > 0
        ):
            raise ValueError(
                f"TouchPlanParams.fallback_gap: expected None or a positive length in m, got "
                f"{self.fallback_gap!r}"
            )
        if self.max_plans < 1:
            raise ValueError(f"TouchPlanParams.max_plans: expected ≥ 1, got {self.max_plans}")


@dataclass(frozen=True)
class TouchPlan:
    """One planned touch: the chosen target on the estimate and the approach line (W, m).

    The touching sphere's centre starts at ``start`` and moves along unit ``direction``; it
    would touch the estimate at ``target`` with its centre at ``target + touch_radius ·
    normal``. The direction is −normal unless an approach model turned it (oblique touch).
    ``choice`` holds the rated candidates."""

    choice: TouchChoice
    target: np.ndarray
    normal: np.ndarray
    start: np.ndarray
    direction: np.ndarray


def inward_approach(points, normals) -> tuple[np.ndarray, np.ndarray]:
    """The default approach model: straight along the inward normal, always possible."""
    return -np.asarray(normals, dtype=np.float64), np.ones(len(points), dtype=bool)


def plan_touch(
    estimate: GpisEstimate,
    obs_p,
    obs_n,
    r,
    R_WF,
    params: TouchPlanParams,
    support_z: float | None = None,
    failed_targets=(),
    accept=None,
    rng: np.random.Generator | None = None,
    viewpoint=None,
    approach=inward_approach,
    accept_plan=None,
    view: DepthView | None = None,
) -> TouchPlan | None:
    """The next touch after observations ``obs_p`` / ``obs_n`` (visual points and contacts,
    (N, 3)) with the touching part at ``r`` (3,) and orientation ``R_WF`` (its +z away from
    the touching side).

    Candidates lie on the estimate within the observations' box grown by ``padding`` (IGEF
    rates them all: the hand starts away from the object, so Algorithm 3's R0 neighbourhood
    would be empty), above ``support_z`` + ``table_margin`` when given, facing away from the
    camera at ``viewpoint`` (3,) when given (``max_view_cos``), with a feasible approach and
    not seen as empty space by the depth ``view`` when given (``free_margin``; its camera is
    the ``viewpoint`` unless one is given) and passing ``accept(points, normals)`` → mask when
    given. ``approach(points, normals)`` →
    ``(directions (K, 3), feasible (K,))`` is the robot's reach model (default: along the
    inward normal). The best-rated ``max_plans`` candidates are turned into plans in rating
    order and the first that ``accept_plan(plan)`` allows (e.g. an IK check) is returned.
    None: no acceptable candidate, or none that would add information (Ψ1 below
    ``rules.min_psi1`` everywhere acceptable, and closer than ``fallback_gap`` to an
    observation). With ``hard_taboo`` no candidate within ``rules.taboo_radius`` of
    ``failed_targets`` is acceptable."""
    if estimate.gpis is None:
        raise ValueError("estimate: empty (no visual points and no contacts to plan from)")
    obs_p = np.asarray(obs_p, dtype=np.float64).reshape(-1, 3)
    if len(obs_p) == 0:
        raise ValueError("obs_p: expected at least one observation to plan a touch from")
    r = np.asarray(r, dtype=np.float64)
    if view is not None and viewpoint is None:
        viewpoint = view.camera_position
    lo, hi = obs_p.min(axis=0) - params.padding, obs_p.max(axis=0) + params.padding
    if support_z is not None:
        lo[2] = max(lo[2], support_z)

    failed = np.asarray(failed_targets, dtype=np.float64).reshape(-1, 3)

    def acceptable(pts, nrm):
        ok = np.ones(len(pts), dtype=bool)
        if params.hard_taboo and len(failed) and params.rules.taboo_radius > 0:
            gap = np.min(np.linalg.norm(pts[:, None, :] - failed[None], axis=2), axis=1)
            ok &= gap > params.rules.taboo_radius
        if support_z is not None:
            ok &= pts[:, 2] > support_z + params.table_margin
        if viewpoint is not None and params.max_view_cos is not None:
            to_camera = np.asarray(viewpoint, dtype=np.float64) - pts
            to_camera /= np.linalg.norm(to_camera, axis=1, keepdims=True)
            ok &= np.sum(nrm * to_camera, axis=1) <= params.max_view_cos
        if view is not None and params.free_margin is not None:
            ok &= ~view.seen_free(pts, params.free_margin)
        ok &= np.asarray(approach(pts, nrm)[1], dtype=bool)
        if accept is not None:
            ok &= np.asarray(accept(pts, nrm), dtype=bool)
        return ok

    towards = obs_p.mean(axis=0) - r
    v_n = towards / max(float(np.linalg.norm(towards)), 1e-9)
    choice = choose_touch(
        params.strategy,
        estimate,
        obs_p,
        obs_n,
        r,
        R_WF,
        v_n,
        np.array([lo, hi]),
        igef=params.igef,
        rules=params.rules,
        spacing=params.candidate_spacing,
        local=False,
        failed_targets=failed_targets,
        accept=acceptable,
        rng=rng,
    )
    if choice is None:
        return None
    pts, nrm = choice.candidates, choice.candidate_normals
    nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
    order = [choice.index] + [int(i) for i in np.argsort(-choice.ratings) if i != choice.index]
    informative = informative_candidates(pts, obs_p, params.igef.sigma1, params.rules.min_psi1)
    if not np.any(informative) and params.fallback_gap is not None:
        gap = np.min(np.linalg.norm(pts[:, None, :] - obs_p[None], axis=2), axis=1)
        informative = gap >= params.fallback_gap
    directions, _ = approach(pts, nrm)
    tried = 0
    for i in order:
        if tried >= params.max_plans:
            break
        if not informative[i]:
            continue
        tried += 1
        d = directions[i] / np.linalg.norm(directions[i])
        start = pts[i] + params.touch_radius * nrm[i] - params.standoff * d
        plan = TouchPlan(choice, pts[i], nrm[i], start, d)
        if accept_plan is None or accept_plan(plan):
            return plan
    return None


@dataclass
class GeometricS2Result:
    """Outcome of :func:`explore_geometric`: the touches, the final estimate, the misses
    (targets whose touch ended more than ``miss_distance`` away or touched nothing) and the
    outside evidence the misses gave (fingertip centres (M, 3) on their paths, W, m; each at
    least ``touch_radius`` outside the object)."""

    contacts: list[Contact]
    estimate: GpisEstimate
    plans: list[TouchPlan]
    misses: int
    free_points: np.ndarray = field(default_factory=lambda: np.empty((0, 3)))


def explore_geometric(
    obj,
    X_WO: RigidTransform,
    visual_p,
    visual_n,
    num_touches: int,
    gpis: GpisParams,
    params: TouchPlanParams | None = None,
    r0=None,
    support_z: float | None = None,
    accept=None,
    max_attempts: int | None = None,
    rng: np.random.Generator | None = None,
    viewpoint=None,
    approach=inward_approach,
    accept_plan=None,
    view: DepthView | None = None,
    free_points=None,
    free_distances=None,
) -> GeometricS2Result:
    """S2 for data generation: ``num_touches`` touches planned by :func:`plan_touch` from the
    visual cloud (``visual_p`` / ``visual_n`` (N, 3), W) and executed as sphere sweeps against
    the ground-truth ``obj`` at ``X_WO`` (``viewpoint``, ``approach``, ``accept_plan``: the
    camera position and the robot's reach model; ``view``: the depth image, targets the camera
    saw as empty are skipped; see :func:`plan_touch`). ``free_points`` (M, 3) /
    ``free_distances`` (M,), m: outside evidence for every fit (e.g. the camera's free space,
    :func:`~vhdrake.surface.estimate.estimate_surface`). A touch that meets
    nothing along the estimated normal (the estimate is off there) is retried from the same
    pre-touch point towards the visual centroid, as HANDLENOCONTACT heads back to known surface;
    both count as a miss, and so does a contact within ``min_novelty`` of an observation (it is
    dropped: nothing new). The touching part starts at ``r0`` (default: 30 cm above the cloud's
    centroid) and after each touch rests at that touch's pre-touch point. Stops early when no
    candidate is left or after ``max_attempts`` (default 3 × touches + 5). With
    ``params.learn_from_misses`` the path of each miss is outside evidence for the next fit."""
    params = params or TouchPlanParams()
    visual_p = np.asarray(visual_p, dtype=np.float64).reshape(-1, 3)
    visual_n = np.asarray(visual_n, dtype=np.float64).reshape(-1, 3)
    if len(visual_p) == 0 or len(visual_n) != len(visual_p):
        raise ValueError(
            f"visual_p/visual_n: expected the same non-zero number of points and normals, "
            f"got {len(visual_p)} and {len(visual_n)}"
        )
    if num_touches < 0:
        raise ValueError(f"num_touches: expected ≥ 0, got {num_touches}")
    empty = np.empty((0, 3))
    prior_p = empty if free_points is None else np.asarray(free_points, dtype=np.float64)
    prior_d = np.empty(0) if free_distances is None else free_distances
    if free_points is not None:
        prior_d = np.broadcast_to(np.asarray(prior_d, dtype=np.float64), (len(prior_p),))
    estimate = estimate_surface(
        visual_p,
        visual_n,
        empty,
        empty,
        gpis,
        free_points=free_points,
        free_distances=free_distances,
    )
    extra: list[tuple[np.ndarray, np.ndarray]] = []  # outside evidence found during S2
    path_free: list[np.ndarray] = []
    taught = 0
    r = visual_p.mean(axis=0) + [0.0, 0.0, 0.3] if r0 is None else np.asarray(r0, dtype=np.float64)
    R = np.eye(3)  # touching part's +z up, away from the table
    contacts: list[Contact] = []
    plans: list[TouchPlan] = []
    failed: list[np.ndarray] = []
    misses = 0
    centroid = visual_p.mean(axis=0)
    attempts = max_attempts if max_attempts is not None else 3 * num_touches + 5
    while len(contacts) < num_touches and attempts > 0:
        attempts -= 1
        cp, cn = contacts_to_arrays(contacts)
        plan = plan_touch(
            estimate,
            np.vstack([visual_p, cp]),
            np.vstack([visual_n, cn]),
            r,
            R,
            params,
            support_z=support_z,
            failed_targets=failed,
            accept=accept,
            rng=rng,
            viewpoint=viewpoint,
            approach=approach,
            accept_plan=accept_plan,
            view=view,
        )
        if plan is None and view is not None and params.view_teaches and taught < 2:
            taught += 1
            evidence = _seen_free_surface(estimate, view, params.free_margin or 0.0, support_z)
            if len(evidence[0]):
                attempts += 1  # planning again is not a touch
                extra.append(evidence)
                estimate = _refit(visual_p, visual_n, contacts, gpis, prior_p, prior_d, extra)
                continue
        if plan is None:
            break
        plans.append(plan)
        contact, paths = _sweep(obj, X_WO, plan, centroid, params, float(len(plans)))
        if contact is not None:
            seen = np.vstack([visual_p, cp])
            if np.min(np.linalg.norm(seen - contact.p_W, axis=1)) < params.min_novelty:
                contact = None  # touched known surface again: no new information
        missed = contact is None or np.linalg.norm(contact.p_W - plan.target) > params.miss_distance
        if missed:
            misses += 1
            failed.append(plan.target)
        learn = missed and params.learn_from_misses and len(paths) > 0
        if learn:
            path = np.vstack(paths)
            extra.append((path, np.full(len(path), params.touch_radius)))
            path_free.append(path)
        if contact is not None:
            contacts.append(contact)
            r, R = plan.start, align_z(R, contact.n_W)
        if learn:  # new outside evidence: refit with everything known
            estimate = _refit(visual_p, visual_n, contacts, gpis, prior_p, prior_d, extra)
        elif contact is not None:
            estimate = estimate.with_contacts(contact.p_W[None], contact.n_W[None])
    free = np.vstack(path_free) if path_free else empty
    return GeometricS2Result(contacts, estimate, plans, misses, free)


def _refit(visual_p, visual_n, contacts, gpis, prior_p, prior_d, extra) -> GpisEstimate:
    """The estimate from everything known: visual points, contacts, the caller's outside
    evidence ``prior_p`` / ``prior_d`` and that found during S2 (``extra``: (points,
    distances) pairs)."""
    cp, cn = contacts_to_arrays(contacts)
    fp = np.vstack([prior_p, *(p for p, _ in extra)])
    fd = np.concatenate([prior_d, *(d for _, d in extra)])
    return estimate_surface(visual_p, visual_n, cp, cn, gpis, free_points=fp, free_distances=fd)


def _seen_free_surface(estimate: GpisEstimate, view: DepthView, margin: float, support_z):
    """Outside evidence where the estimate's surface lies in space ``view`` saw as empty:
    mesh vertices seen free by more than ``margin`` (m), one per 1 cm voxel, at half their
    :meth:`DepthView.free_radius` (a sphere sampled in 26 directions; the table below
    ``support_z`` counts as free); (points (M, 3), distances (M,)), W, m."""
    if estimate.mesh is None:
        return np.empty((0, 3)), np.empty(0)
    v = np.asarray(estimate.mesh.vertices, dtype=np.float64)
    v = v[view.seen_free(v, margin)]
    if len(v) == 0:
        return np.empty((0, 3)), np.empty(0)
    _, first = np.unique(np.floor(v / 0.01).astype(np.int64), axis=0, return_index=True)
    v = v[np.sort(first)]
    d = 0.5 * view.free_radius(v, floor_z=support_z)
    return v[d > 0], d[d > 0]


def _sweep(obj, X_WO, plan: TouchPlan, centroid, params: TouchPlanParams, time: float):
    """One geometric touch of ``plan``: along its direction, then (touching nothing) from the
    same pre-touch point towards ``centroid``. Returns the contact or None, and the fingertip
    centres along each path swept up to the contact (the travelled, empty space; W, m)."""
    paths: list[np.ndarray] = []
    for direction in (plan.direction, centroid - plan.start):
        try:
            touch = sweep_spheres(
                obj, X_WO, plan.start, direction, params.max_travel, params.touch_radius, time=time
            )
        except ValueError:  # the pre-touch point lies inside the object
            break
        travel = params.max_travel if touch is None else touch.travel
        paths.append(swept_centres(plan.start, direction, travel, params.free_path_spacing))
        if touch is not None:
            return touch.contact, paths
    return None, paths
