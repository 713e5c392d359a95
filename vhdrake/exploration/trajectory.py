"""Fingertip trajectories (thesis §3.1.1): GENERATETRAJECTORY, HANDLENOCONTACT and
FOLLOWTRAJECTORY.

Cubic Béziers (eq 3.74) with linear extension past τ = 1 and slerp orientation (eq 3.84):
:class:`BezierTrajectory`; :func:`approach_trajectory` (eq 3.83) and
:func:`clear_approach_trajectory` (eq 3.83 kept outside the estimate), :func:`recovery_trajectory`
(eq 3.86); :func:`follow_step` (eqs 3.2–3.4). Positions in W, m; rotations ``R_WF``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vhdrake.core.rotations import align_z, rotation_vector, slerp
from vhdrake.exploration._checks import unit, vec3

# 16-point Gauss–Legendre rule on [0, 1] for arc lengths (eq 3.66).
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W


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
        object.__setattr__(self, "_slerp", slerp(self.R0, self.R1))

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
        """T_R(τ) = R0 · exp(τ · log(R0ᵀ R1)) (slerp, R_WF); R1 beyond τ = 1."""
        return self._slerp(float(np.clip(tau, 0.0, 1.0))).as_matrix()

    def angular_rate_W(self, tau: float) -> np.ndarray:
        """dT_R/dτ as an angular velocity in W (rad per unit τ): the slerp's rotation vector
        ``log(R0ᵀ R1)`` (in R0's frame) expressed in W; zero beyond τ = 1."""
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
    r, v_n, t_p, t_n = vec3("r", r), unit("v_n", v_n), vec3("t_p", t_p), unit("t_n", t_n)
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
    r, v_n, t_p, t_n = vec3("r", r), unit("v_n", v_n), vec3("t_p", t_p), unit("t_n", t_n)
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
        center = vec3("center", center)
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
    r, v_n, c_p, c_n = vec3("r", r), unit("v_n", v_n), vec3("c_p", c_p), unit("c_n", c_n)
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
