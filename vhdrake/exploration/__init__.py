"""Next-best-touch exploration (thesis §3.1, §3.3): pure algorithms, no Drake.

All positions are in the world frame W, metres; normals are unit **outward** normals; rotation
matrices are ``R_WF`` (fingertip frame F in W). The fingertip frame's +z axis is the
direction *away* from its sensing pad: the pad faces −z, so the fingertip is aligned with a
surface when ``R_WF[:, 2]`` equals the outward normal (Ψ4 of eq 3.67 is 1 then).

Contents
--------
* Rating (RATEANDSELECTTARGET): :func:`igef_terms` / :func:`igef_rating` (Ψ1–Ψ4, eqs
  3.61–3.68, Algorithm 3), :func:`gpv_rating` (GP variance, eq 3.57), :func:`rnd_rating`, and
  :func:`select_target`.
* Candidates: :func:`candidate_surface` (marching cubes of the GPIS mean at 5 mm,
  Algorithm 3; local box of radius R0 for IGEF, the whole estimate for GP-V/RND), filtered by
  :class:`CandidateRules`; :func:`choose_touch` is the whole RATEANDSELECTTARGET step.
* Trajectories (GENERATETRAJECTORY, HANDLENOCONTACT): :class:`BezierTrajectory` (cubic Bézier,
  eq 3.74, with linear extension past τ = 1 and slerp orientation, eq 3.84),
  :func:`approach_trajectory` (eq 3.83), :func:`recovery_trajectory` (eq 3.86).
* Following (FOLLOWTRAJECTORY): :func:`follow_step` (eqs 3.2–3.4).
* Termination (§3.6.1): :func:`explored_fraction` (eqs 3.48–3.49, harness only — it needs the
  ground truth) and :class:`TerminationMonitor`.

Tuning parameters the thesis leaves open (Table 3.1), chosen here (see :class:`IgefParams`):
σ1 = 4.5 cm, μ3 = 4 cm, σ3 = 1 cm, σα = 0.7 rad (Ψ4 = e^{−1} at a ~60° turn: rotation
counts but does not forbid going round an edge). They come from a grid of IGEF runs on the
whole exploration set, seeds 0–2 (``apps/tune_exploration.py``; the README lists the grid):
against the first choice σ1 = μ3 = 3 cm (picked on the simulated sphere) they lower the mean
final surface RMSE from 4.2 to 3.6 mm at about 10 % more path. With the candidate rule
``CandidateRules.min_psi1`` = 0.36, candidates lie at least 3 cm from every contact, and
Ψ2 prefers the next touch at 4 cm, where the 2 cm discs that neighbouring contacts explore
just meet.

One deviation: Ψ2 aggregates contacts with ``max`` instead of the sum of eq 3.64
(``IgefParams.psi2_aggregate``). With the sum, a candidate over explored surface sits near μ3
of many contacts and outscores the frontier, so the path turns back into explored regions and
stalls ("stuck" at 45–75 % on the sphere); with ``max`` every seed reached 80 %. The benchmark
sweeps σ1, σ3, μ3, σα (``apps/bench_exploration.py --sweep``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

STRATEGIES = ("rnd", "gpv", "igef")

# 16-point Gauss–Legendre rule on [0, 1] for arc lengths (eq 3.66).
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W


def check_strategy(strategy: str) -> str:
    if strategy not in STRATEGIES:
        raise ValueError(f"strategy: expected one of {STRATEGIES}, got {strategy!r}")
    return strategy


def _vec3(name: str, value) -> np.ndarray:
    v = np.asarray(value, dtype=np.float64).reshape(-1)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: expected 3 finite numbers, got {value!r}")
    return v


def _unit(name: str, value) -> np.ndarray:
    v = _vec3(name, value)
    n = np.linalg.norm(v)
    if n < 1e-12:
        raise ValueError(f"{name}: expected a non-zero direction, got {value!r}")
    return v / n


def _points(name: str, value) -> np.ndarray:
    a = np.asarray(value, dtype=np.float64)
    if a.ndim == 1 and a.shape == (3,):
        a = a[None]
    if a.ndim != 2 or a.shape[1] != 3 or not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected a finite (N, 3) array, got shape {a.shape}")
    return a


# ------------------------------------------------------------------------------------ rotations
def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def rotation_from_vector(w) -> np.ndarray:
    """Rodrigues: the rotation matrix of rotation vector ``w`` (axis × angle, rad)."""
    w = np.asarray(w, dtype=np.float64)
    theta = float(np.linalg.norm(w))
    if theta < 1e-12:
        return np.eye(3) + _skew(w)
    K = _skew(w / theta)
    return np.eye(3) + math.sin(theta) * K + (1.0 - math.cos(theta)) * (K @ K)


def rotation_vector(R) -> np.ndarray:
    """Inverse of :func:`rotation_from_vector`: axis × angle (rad) of rotation matrix ``R``."""
    R = np.asarray(R, dtype=np.float64)
    c = np.clip(0.5 * (np.trace(R) - 1.0), -1.0, 1.0)
    theta = math.acos(c)
    v = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if theta < 1e-6:
        return v
    if math.pi - theta < 1e-4:  # near π: axis from the symmetric part
        M = 0.5 * (R + np.eye(3))
        axis = M[:, int(np.argmax(np.diag(M)))]
        axis = axis / np.linalg.norm(axis)
        if np.dot(axis, v) < 0:
            axis = -axis
        return theta * axis
    return theta / math.sin(theta) * v


def rotation_angle(R_a, R_b) -> float:
    """Angle (rad) of the relative rotation between two rotation matrices."""
    c = 0.5 * (np.trace(np.asarray(R_a).T @ np.asarray(R_b)) - 1.0)
    return math.acos(float(np.clip(c, -1.0, 1.0)))


def align_z(R0, direction) -> np.ndarray:
    """getRotation of Algorithm 2: ``R0`` turned by the smallest rotation that takes its z axis
    onto ``direction`` (unit, W)."""
    R0 = np.asarray(R0, dtype=np.float64)
    d = _unit("direction", direction)
    z = R0[:, 2]
    axis = np.cross(z, d)
    s, c = np.linalg.norm(axis), float(np.clip(np.dot(z, d), -1.0, 1.0))
    if s < 1e-12:
        if c > 0:
            return R0.copy()
        axis = R0[:, 0]  # opposite: turn half way round the fingertip's x axis
        return rotation_from_vector(math.pi * axis) @ R0
    return rotation_from_vector(axis / s * math.atan2(s, c)) @ R0


# ---------------------------------------------------------------------------------- trajectories
def bezier_points(b: np.ndarray, tau) -> np.ndarray:
    """Cubic Bézier (eq 3.74) with control points ``b`` (4, 3) at ``tau`` (M,) → (M, 3)."""
    t = np.asarray(tau, dtype=np.float64).reshape(-1, 1)
    u = 1.0 - t
    return u**3 * b[0] + 3 * t * u**2 * b[1] + 3 * t**2 * u * b[2] + t**3 * b[3]


def bezier_derivative(b: np.ndarray, tau) -> np.ndarray:
    """dT/dτ of the cubic Bézier (eq 3.76) → (M, 3)."""
    t = np.asarray(tau, dtype=np.float64).reshape(-1, 1)
    u = 1.0 - t
    return 3 * u**2 * (b[1] - b[0]) + 6 * t * u * (b[2] - b[1]) + 3 * t**2 * (b[3] - b[2])


def bezier_lengths(b: np.ndarray) -> np.ndarray:
    """Arc lengths (eq 3.66) of many cubic Béziers: ``b`` (K, 4, 3) → (K,), Gauss–Legendre."""
    t = _GL_X[None, :, None]
    u = 1.0 - t
    d = (
        3 * u**2 * (b[:, None, 1] - b[:, None, 0])
        + 6 * t * u * (b[:, None, 2] - b[:, None, 1])
        + 3 * t**2 * (b[:, None, 3] - b[:, None, 2])
    )
    return np.linalg.norm(d, axis=2) @ _GL_W


def approach_control_points(r, v_n, s_p, s_n) -> np.ndarray:
    """Control points of eq 3.83 for many targets: ``s_p``, ``s_n`` (K, 3) → (K, 4, 3).

    b0 = r, b1 = r − ⅓k v_n, b2 = s_p + ⅓k s_n, b3 = s_p with k = ‖r − s_p‖ (eq 3.81): leave
    against the last approach direction ``v_n`` (REQ 3), arrive along −s_n (REQ 4)."""
    s_p, s_n = np.atleast_2d(s_p), np.atleast_2d(s_n)
    k = np.linalg.norm(s_p - r, axis=1, keepdims=True)
    b = np.empty((len(s_p), 4, 3))
    b[:, 0] = r
    b[:, 1] = r - k / 3.0 * v_n
    b[:, 2] = s_p + k / 3.0 * s_n
    b[:, 3] = s_p
    return b


@dataclass(frozen=True)
class BezierTrajectory:
    """T_p(τ) (cubic Bézier, or a chain of them, W, m) and T_R(τ) (slerp from R0 to R1) for
    τ ∈ [0, 1]; a chain of S segments gives each segment an equal share of τ.

    Beyond τ = 1 the position continues along the end tangent (the trajectory extension of
    §3.1.1) and the orientation stays R1. Eq 3.84 interpolates rotation matrices linearly; a
    linear blend of two rotations is not a rotation, so this uses the geodesic (slerp), which
    is what the fingertip can actually follow."""

    control_points: np.ndarray  # (4, 3) or (S, 4, 3), m
    R0: np.ndarray  # (3, 3) start orientation R_WF
    R1: np.ndarray  # (3, 3) end orientation R_WF

    def __post_init__(self):
        b = np.asarray(self.control_points, dtype=np.float64)
        b = b.reshape(-1, 4, 3)
        if not np.all(np.isfinite(b)):
            raise ValueError("control_points: contains NaN or infinite values")
        object.__setattr__(self, "control_points", b[0] if len(b) == 1 else b)
        object.__setattr__(self, "_segments", b)
        object.__setattr__(self, "_w", rotation_vector(np.asarray(self.R0).T @ self.R1))

    def __deepcopy__(self, memo):
        return self

    @property
    def end(self) -> np.ndarray:
        return self._segments[-1, 3]

    @property
    def length(self) -> float:
        return float(np.sum(bezier_lengths(self._segments)))

    def _split(self, t: np.ndarray):
        n = len(self._segments)
        t = np.clip(t, 0.0, 1.0) * n
        seg = np.minimum(t.astype(int), n - 1)
        return seg, t - seg, n

    def position(self, tau) -> np.ndarray:
        t = np.atleast_1d(np.asarray(tau, dtype=np.float64))
        seg, u, _ = self._split(t)
        out = np.empty((len(t), 3))
        for k in np.unique(seg):
            m = seg == k
            out[m] = bezier_points(self._segments[k], u[m])
        beyond = t > 1.0
        if np.any(beyond):
            d1 = self.velocity([1.0])[0]
            out[beyond] = self.end + (t[beyond, None] - 1.0) * d1
        return out

    def velocity(self, tau) -> np.ndarray:
        """dT_p/dτ (m per unit τ)."""
        t = np.atleast_1d(np.asarray(tau, dtype=np.float64))
        seg, u, n = self._split(t)
        out = np.empty((len(t), 3))
        for k in np.unique(seg):
            m = seg == k
            out[m] = n * bezier_derivative(self._segments[k], u[m])
        return out

    def orientation(self, tau: float) -> np.ndarray:
        t = float(np.clip(tau, 0.0, 1.0))
        return np.asarray(self.R0) @ rotation_from_vector(t * self._w)

    def angular_rate_W(self, tau: float) -> np.ndarray:
        """dT_R/dτ as an angular velocity in W (rad per unit τ); zero beyond τ = 1."""
        if tau >= 1.0:
            return np.zeros(3)
        return np.asarray(self.R0) @ self._w

    def closest_tau(self, p, tau_min: float, tau_max: float, samples: int = 48) -> float:
        """argmin over τ ∈ [tau_min, tau_max] of ‖p − T(τ)‖ (sampled, then refined)."""
        if tau_max <= tau_min:
            return tau_min
        taus = np.linspace(tau_min, tau_max, samples)
        i = int(np.argmin(np.linalg.norm(self.position(taus) - p, axis=1)))
        lo, hi = taus[max(i - 1, 0)], taus[min(i + 1, samples - 1)]
        fine = np.linspace(lo, hi, 17)
        return float(fine[int(np.argmin(np.linalg.norm(self.position(fine) - p, axis=1)))])


def approach_trajectory(r, R0, v_n, t_p, t_n) -> BezierTrajectory:
    """GENERATETRAJECTORY (eq 3.83): from r (leaving along −v_n) to t_p (arriving along −t_n);
    orientation from R0 to getRotation(R0, t_n)."""
    r, v_n, t_p, t_n = _vec3("r", r), _unit("v_n", v_n), _vec3("t_p", t_p), _unit("t_n", t_n)
    b = approach_control_points(r, v_n, t_p[None], t_n[None])[0]
    return BezierTrajectory(b, np.asarray(R0, dtype=np.float64), align_z(R0, t_n))


def clear_approach_trajectory(
    r,
    R0,
    v_n,
    t_p,
    t_n,
    isp,
    margin: float = 0.0,
    scales=(1.0, 1.5, 2.0, 3.0, 4.0, 6.0),
    samples: int = 24,
    center=None,
    clear_radius: float | None = None,
) -> BezierTrajectory:
    """Eq 3.83 with the smallest tangent scale k = scale × ‖r − t_p‖ (REQ 3/4 leave k > 0
    free) whose path stays outside the *estimated* surface: ``isp(points) < −margin`` (m; the
    ISP is about a signed distance near the data) at samples with τ ∈ [0.1, 0.9].

    A far target on the other side of the object (typical for GP-V) otherwise gets a path
    straight through the object, which touches it again next to the last contact and, the
    rating being unchanged, picks the same target forever. A target opposite the start cannot
    be cleared by any k (the curve's midpoint stays at the centre); then, given ``center`` and
    ``clear_radius`` (m), the path goes through a via point ``clear_radius`` from ``center``
    (two Béziers, tangent continuous). Otherwise the scale with the fewest samples inside."""
    r, v_n, t_p, t_n = _vec3("r", r), _unit("v_n", v_n), _vec3("t_p", t_p), _unit("t_n", t_n)
    k0 = float(np.linalg.norm(r - t_p))
    taus = np.linspace(0.1, 0.9, samples)
    best, best_inside = None, None
    for scale in scales:
        k = scale * k0
        b = np.array([r, r - k / 3.0 * v_n, t_p + k / 3.0 * t_n, t_p])
        inside = int(np.sum(np.asarray(isp(bezier_points(b, taus))) > -margin))
        if best is None or inside < best_inside:
            best, best_inside = b, inside
        if inside == 0:
            break
    if best_inside and center is not None and clear_radius is not None:
        center = _vec3("center", center)
        mid = 0.5 * (r + t_p) - center
        if np.linalg.norm(mid) < 0.2 * clear_radius:  # nearly opposite: go round sideways
            mid = np.cross(r - center, t_p - r)
            if np.linalg.norm(mid) < 1e-9:
                mid = np.cross(r - center, [1.0, 0.0, 0.0])
                if np.linalg.norm(mid) < 1e-9:
                    mid = np.cross(r - center, [0.0, 1.0, 0.0])
            mid = np.cross(mid, r - center)  # in the plane of r and the detour
        via = center + clear_radius * mid / np.linalg.norm(mid)
        u = t_p - r
        u = u / max(np.linalg.norm(u), 1e-12)
        k1, k2 = float(np.linalg.norm(via - r)), float(np.linalg.norm(t_p - via))
        chain = np.array(
            [
                [r, r - k1 / 3.0 * v_n, via - k1 / 3.0 * u, via],
                [via, via + k2 / 3.0 * u, t_p + k2 / 3.0 * t_n, t_p],
            ]
        )
        inside = int(
            np.sum(np.asarray(isp(bezier_points(chain[0], taus[samples // 2 :]))) > -margin)
            + np.sum(np.asarray(isp(bezier_points(chain[1], taus[: samples // 2]))) > -margin)
        )
        if inside < best_inside:
            best = chain
    return BezierTrajectory(best, np.asarray(R0, dtype=np.float64), align_z(R0, t_n))


def recovery_trajectory(r, R0, v_n, c_p, c_n) -> BezierTrajectory:
    """HANDLENOCONTACT (eq 3.86): from r (continuing along the current direction v_n) back to
    the last contact c_p, arriving along +c_n, i.e. from inside the estimated surface, so the
    path must cross the object (Fig 3.4). Orientation turns towards getRotation(R0, −c_n)."""
    r, v_n, c_p, c_n = _vec3("r", r), _unit("v_n", v_n), _vec3("c_p", c_p), _unit("c_n", c_n)
    k = float(np.linalg.norm(r - c_p))
    b = np.array([r, r + k / 3.0 * v_n, c_p - k / 3.0 * c_n, c_p])
    return BezierTrajectory(b, np.asarray(R0, dtype=np.float64), align_z(R0, -c_n))


def follow_step(
    traj: BezierTrajectory,
    tau: float,
    p_WF,
    R_WF,
    v0: float,
    kp_pos: float,
    kp_ori: float,
    lookahead: float = 0.25,
) -> tuple[np.ndarray, np.ndarray, float]:
    """One FOLLOWTRAJECTORY iteration: ``(v_WF (3,), w_WF (3,), new τ)``.

    τ ← argmin over [τ, τ + lookahead] of ‖r − T(τ*)‖ (monotone, may pass 1: extension);
    v* = dT/dτ + k_p,pos (T(τ) − r) (eq 3.2, k_p,pos in 1/unit-τ, since dT/dτ is in m per
    unit τ); v_t = v0 v*/‖v*‖ (eq 3.3, m/s). Angular velocity (eq 3.4) in W, rad/s: the feed
    forward dT_R/dτ · dτ/dt (dτ/dt = v0/‖dT/dτ‖) plus k_p,ori (1/s) times the rotation vector
    from R to T_R(τ)."""
    p = np.asarray(p_WF, dtype=np.float64)
    tau = traj.closest_tau(p, tau, tau + lookahead)
    d = traj.velocity(tau)[0]
    v_star = d + kp_pos * (traj.position(tau)[0] - p)
    n = float(np.linalg.norm(v_star))
    v = v0 * v_star / n if n > 1e-12 else np.zeros(3)
    dtau_dt = v0 / max(float(np.linalg.norm(d)), 1e-6)
    R = np.asarray(R_WF, dtype=np.float64)
    R_des = traj.orientation(tau)
    w = traj.angular_rate_W(tau) * dtau_dt + kp_ori * (R @ rotation_vector(R.T @ R_des))
    return v, w, tau


# --------------------------------------------------------------------------------------- rating
@dataclass(frozen=True, kw_only=True)
class IgefParams:
    """Tuning of the Information Gain Estimation Function (eqs 3.61–3.68; Table 3.1)."""

    sigma1: float = 0.045  # σ1 of Ψ1, m
    sigma3: float = 0.01  # σ3 of Ψ2, m
    mu3: float = 0.04  # μ3 of Ψ2: preferred distance to previous contacts, m
    sigma_alpha: float = 0.7  # σα of Ψ4, rad
    R0: float = 0.05  # candidate radius around the fingertip (Algorithm 3), m
    # Aggregate of Ψ2 over contacts: "sum" (eq 3.64) or "max". The sum grows with the number
    # of contacts around a candidate, so over explored surface it outweighs Ψ1 and the path
    # turns back into explored regions; "max" keeps Ψ2 in [0, 1] (see the benchmark sweep).
    psi2_aggregate: str = "max"

    def __post_init__(self):
        if self.psi2_aggregate not in ("sum", "max"):
            raise ValueError(
                f"IgefParams.psi2_aggregate: expected 'sum' or 'max', got {self.psi2_aggregate!r}"
            )
        for name in ("sigma1", "sigma3", "mu3", "sigma_alpha", "R0"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"IgefParams.{name}: expected a positive number, got {v!r}")


def igef_terms(
    s_p, s_n, contacts_p, r, v_n, R_WF, params: IgefParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Ψ1..Ψ4 (each (K,)) for candidates ``s_p``/``s_n`` (K, 3) (Algorithm 3).

    Ψ1 = min_c (1 − exp(−‖s−c‖²/σ1²)) (eqs 3.61, 3.63); Ψ2 = Σ_c exp(−(‖s−c‖−μ3)²/σ3²)
    (eqs 3.62, 3.64); Ψ3 = 1/Len(T_r,s) with T of eq 3.83 (eqs 3.65, 3.66, 1/m);
    Ψ4 = exp(−2 sin²(½ arccos(R_z·s_n))/σα²) (eq 3.67; Algorithm 3 prints ``1 − exp``,
    which contradicts the text: Ψ4 must be 1 for zero rotation)."""
    s_p, s_n, C = _points("s_p", s_p), _points("s_n", s_n), _points("contacts_p", contacts_p)
    r, v_n = _vec3("r", r), _unit("v_n", v_n)
    d = np.linalg.norm(s_p[:, None, :] - C[None, :, :], axis=2)  # (K, N)
    psi1 = np.min(1.0 - np.exp(-(d**2) / params.sigma1**2), axis=1)
    k2 = np.exp(-((d - params.mu3) ** 2) / params.sigma3**2)
    psi2 = np.sum(k2, axis=1) if params.psi2_aggregate == "sum" else np.max(k2, axis=1)
    lengths = bezier_lengths(approach_control_points(r, v_n, s_p, s_n))
    psi3 = 1.0 / np.maximum(lengths, 1e-6)
    cos_a = np.clip(s_n @ np.asarray(R_WF, dtype=np.float64)[:, 2], -1.0, 1.0)
    psi4 = np.exp(-2.0 * np.sin(0.5 * np.arccos(cos_a)) ** 2 / params.sigma_alpha**2)
    return psi1, psi2, psi3, psi4


def igef_rating(s_p, s_n, contacts_p, r, v_n, R_WF, params: IgefParams) -> np.ndarray:
    """Ψ = Ψ1 Ψ2 Ψ3 Ψ4 (eq 3.68) for each candidate, (K,)."""
    psi1, psi2, psi3, psi4 = igef_terms(s_p, s_n, contacts_p, r, v_n, R_WF, params)
    return psi1 * psi2 * psi3 * psi4


def gpv_rating(estimate, s_p) -> np.ndarray:
    """GP-V: posterior variance of the estimate at the candidates (eq 3.57), (K,)."""
    return np.asarray(estimate.variance(_points("s_p", s_p)), dtype=np.float64)


def rnd_rating(num: int, rng: np.random.Generator) -> np.ndarray:
    """RND: uniform random ratings, so the argmax is a uniformly random candidate."""
    return rng.random(num)


def select_target(ratings: np.ndarray, rng: np.random.Generator | None = None) -> int:
    """argmax of the ratings; exact ties (e.g. GP-V's saturated prior variance far from all
    contacts) are broken uniformly at random when ``rng`` is given."""
    ratings = np.asarray(ratings, dtype=np.float64)
    if ratings.size == 0:
        raise ValueError("ratings: no candidates to select from")
    if not np.all(np.isfinite(ratings)):
        raise ValueError("ratings: contains NaN or infinite values")
    top = float(ratings.max())
    best = np.flatnonzero(ratings >= top - 1e-12 * max(abs(top), 1.0))
    if rng is None or len(best) == 1:
        return int(best[0])
    return int(best[rng.integers(len(best))])


# ----------------------------------------------------------------------------------- candidates
def candidate_surface(
    estimate, bounds, spacing: float = 0.005, max_samples: int = 72
) -> tuple[np.ndarray, np.ndarray]:
    """Marching-cubes vertices of the estimate's zero level set in ``bounds`` (2, 3) with the
    GPIS outward normals: ``(points (K, 3), normals (K, 3))``; empty when the surface does not
    cross the box. ``spacing`` m (5 mm in Algorithm 3), at most ``max_samples`` per axis."""
    b = np.asarray(bounds, dtype=np.float64)
    res = np.clip(np.ceil((b[1] - b[0]) / spacing).astype(int) + 1, 3, max_samples)
    try:
        mesh = estimate.gpis.mesh(b, res)
    except ValueError:
        return np.empty((0, 3)), np.empty((0, 3))
    pts = np.asarray(mesh.vertices, dtype=np.float64)
    nrm = np.asarray(mesh.vertex_normals, dtype=np.float64)
    return pts, nrm


# ---------------------------------------------------------------------------- target selection
@dataclass(frozen=True, kw_only=True)
class CandidateRules:
    """Which points of the estimated surface may become touch targets (our additions to
    Algorithm 2; each can be switched off). Distances in m.

    * ``min_psi1`` (IGEF only): skip candidates whose Ψ1 is below this level: they lie so close
      to an observation that a touch adds hardly any surface (0.36: 3 cm with σ1 = 4.5 cm, 2 cm
      = r_E with σ1 = 3 cm).
      Without it Ψ3 = 1/length prefers 1 cm steps over explored surface and the fingertip
      random-walks there. None: off.
    * ``taboo_radius``: skip candidates this close to a target a touch missed by more than Δm:
      the estimate there was wrong, and re-planning it repeats the miss. 0: off.
    * ``front_tolerance`` / ``front_radius``: skip candidates more than ``front_tolerance``
      in front of the tangent plane of an observation within ``front_radius``. The thin-plate
      estimate grows sheets a few cm outside well-touched faces, and targets there are missed
      over and over; the real surface near a contact lies behind its tangent plane except in
      concavities. None: off.
    """

    min_psi1: float | None = 0.36
    taboo_radius: float = 0.02
    front_tolerance: float | None = 0.008
    front_radius: float = 0.04

    def __post_init__(self):
        if self.min_psi1 is not None and not 0.0 <= self.min_psi1 < 1.0:
            raise ValueError(
                f"CandidateRules.min_psi1: expected None or [0, 1), got {self.min_psi1!r}"
            )
        for name in ("taboo_radius", "front_tolerance"):
            v = getattr(self, name)
            if v is not None and not (np.isfinite(v) and v >= 0.0):
                raise ValueError(f"CandidateRules.{name}: expected a length ≥ 0 in m, got {v!r}")
        if not (np.isfinite(self.front_radius) and self.front_radius > 0.0):
            raise ValueError(
                f"CandidateRules.front_radius: expected a positive length in m, got "
                f"{self.front_radius!r}"
            )


def valid_candidates(pts, nrm, obs_p, obs_n, failed_targets, rules: CandidateRules) -> np.ndarray:
    """Mask (K,) of candidates neither near a missed target nor in front of a nearby
    observation (``obs_p`` / ``obs_n`` (N, 3), outward normals)."""
    keep = np.ones(len(pts), dtype=bool)
    if len(pts) == 0:
        return keep
    failed = np.asarray(failed_targets, dtype=np.float64).reshape(-1, 3)
    if len(failed) and rules.taboo_radius > 0:
        d = np.min(np.linalg.norm(pts[:, None, :] - failed[None], axis=2), axis=1)
        keep &= d > rules.taboo_radius
    if rules.front_tolerance is not None and len(obs_p):
        diff = pts[:, None, :] - obs_p[None]  # (K, N, 3)
        near = np.einsum("knj,knj->kn", diff, diff) < rules.front_radius**2
        height = np.einsum("knj,nj->kn", diff, obs_n)
        keep &= ~np.any(near & (height > rules.front_tolerance), axis=1)
    return keep


def informative_candidates(pts, obs_p, sigma1: float, min_psi1: float | None) -> np.ndarray:
    """Mask (K,) of candidates with Ψ1 (eq 3.63) ≥ ``min_psi1`` (all, if None)."""
    if min_psi1 is None or len(pts) == 0 or len(obs_p) == 0:
        return np.ones(len(pts), dtype=bool)
    d2 = np.min(np.sum((pts[:, None, :] - obs_p[None]) ** 2, axis=2), axis=1)
    return 1.0 - np.exp(-d2 / sigma1**2) >= min_psi1


@dataclass(frozen=True)
class TouchChoice:
    """RATEANDSELECTTARGET's answer: the rated candidates (K, 3) on the estimate (W, m) with
    their outward normals (K, 3) and ratings (K,), and the ``index`` of the selected one."""

    candidates: np.ndarray
    candidate_normals: np.ndarray
    ratings: np.ndarray
    index: int

    @property
    def target(self) -> np.ndarray:
        return self.candidates[self.index]

    @property
    def normal(self) -> np.ndarray:
        """Outward unit normal at the target."""
        n = self.candidate_normals[self.index]
        return n / max(float(np.linalg.norm(n)), 1e-12)


def choose_touch(
    strategy: str,
    estimate,
    obs_p,
    obs_n,
    r,
    R_WF,
    v_n,
    global_bounds,
    *,
    igef: IgefParams,
    rules: CandidateRules,
    spacing: float = 0.005,
    local: bool = True,
    failed_targets=(),
    accept=None,
    rng: np.random.Generator | None = None,
) -> TouchChoice | None:
    """RATEANDSELECTTARGET (Algorithm 2) from the touch position ``r`` / orientation ``R_WF``
    after moving along unit ``v_n``, given the observations so far ``obs_p`` / ``obs_n`` (N, 3)
    (contacts, and visual points in stage S2). The one target selection of the fingertip
    exploration (:class:`~vhdrake.systems.planners.exploration_planner.ExplorationPlanner`) and of
    touches on ARMAR-6 and in data generation.

    Candidates: marching-cubes vertices of the estimate (Algorithm 3); IGEF with ``local``
    first takes those within R0 of ``r``, then — when none is left after the rules — those in
    ``global_bounds`` (2, 3); GP-V and RND always the global ones. ``accept(points, normals)``
    → mask adds the caller's constraints (e.g. above the table, reachable). Returns None when
    the estimate has no acceptable surface."""
    check_strategy(strategy)
    obs_p = _points("obs_p", obs_p) if len(obs_p) else np.empty((0, 3))
    obs_n = np.asarray(obs_n, dtype=np.float64).reshape(-1, 3)
    r = _vec3("r", r)

    def pool(bounds, radius=None):
        pts, nrm = candidate_surface(estimate, bounds, spacing)
        keep = np.ones(len(pts), dtype=bool)
        if radius is not None:
            keep &= np.linalg.norm(pts - r, axis=1) < radius
        if accept is not None and len(pts):
            keep &= np.asarray(accept(pts, nrm), dtype=bool)
        pts, nrm = pts[keep], nrm[keep]
        valid = valid_candidates(pts, nrm, obs_p, obs_n, failed_targets, rules)
        if np.any(valid):
            pts, nrm = pts[valid], nrm[valid]
        return pts, nrm

    pts = np.empty((0, 3))
    if strategy == "igef" and local:
        pts, nrm = pool(np.array([r - igef.R0, r + igef.R0]), igef.R0)
        keep = informative_candidates(pts, obs_p, igef.sigma1, rules.min_psi1)
        pts, nrm = pts[keep], nrm[keep]
    if len(pts) == 0:
        pts, nrm = pool(np.asarray(global_bounds, dtype=np.float64))
        if strategy == "igef":
            keep = informative_candidates(pts, obs_p, igef.sigma1, rules.min_psi1)
            if np.any(keep):
                pts, nrm = pts[keep], nrm[keep]
    if len(pts) == 0:
        return None
    if strategy == "igef":
        ratings = igef_rating(pts, nrm, obs_p, r, v_n, R_WF, igef)
    elif strategy == "gpv":
        ratings = gpv_rating(estimate, pts)
    else:
        ratings = rnd_rating(len(pts), rng if rng is not None else np.random.default_rng())
    return TouchChoice(pts, nrm, ratings, select_target(ratings, rng))


# ---------------------------------------------------------------------------------- termination
def explored_fraction(surface_points, contacts_p, r_E: float = 0.02) -> float:
    """E_n / |M| (eqs 3.48–3.49): fraction of (area-uniform) ground-truth surface samples
    within ``r_E`` m of any contact. Harness-side: it needs the ground truth."""
    M = _points("surface_points", surface_points)
    if len(contacts_p) == 0:
        return 0.0
    return float(np.mean(explored_mask(M, contacts_p, r_E)))


def explored_mask(surface_points, contacts_p, r_E: float = 0.02) -> np.ndarray:
    """Boolean (M,) mask e_n(m) of eq 3.48."""
    from scipy.spatial import cKDTree

    C = _points("contacts_p", contacts_p)
    d, _ = cKDTree(C).query(np.asarray(surface_points, dtype=np.float64), k=1)
    return d < r_E


@dataclass
class TerminationMonitor:
    """The two stop rules of §3.6.1, fed with the explored fraction after each contact.

    ``update(fraction)`` returns ``"explored"`` when ``fraction ≥ target`` (80 %),
    ``"stuck"`` after ``patience`` (10) successive contacts that each raised it by less than
    ``min_gain`` (no new information), else ``None``."""

    target: float = 0.8
    patience: int = 10
    min_gain: float = 1e-9
    best: float = 0.0
    stale: int = 0

    def update(self, fraction: float) -> str | None:
        if not np.isfinite(fraction):
            raise ValueError(f"fraction: expected a finite explored fraction, got {fraction!r}")
        if fraction >= self.target:
            return "explored"
        if fraction > self.best + self.min_gain:
            self.best, self.stale = fraction, 0
        else:
            self.stale += 1
        return "stuck" if self.stale >= self.patience else None
