"""Cartesian position/velocity control with null-space joint-limit avoidance (thesis §4.5.2).

Three layers, as on ARMAR-6 (eqs 4.2–4.7):

1. Cartesian position controller: the pose error between the actual end-effector pose ``X_WE``
   and the target ``X_WD`` gives a bounded Cartesian twist ``V_WE = [ω; v]`` (world frame,
   rad/s and m/s): proportional gains, plus (optionally) the target's own twist as velocity
   feed-forward, then the angular and linear parts are clipped in norm. Without feed-forward a
   target moving at speed v is followed ``v / kp`` behind (1.3 cm at 4 cm/s and 3/s).
2. Cartesian velocity controller: ``θ̇ = J⁺ V`` with the damped pseudo-inverse
   ``J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹`` of the 6×n arm Jacobian (eq 4.2).
3. Null-space controller: the joint-limit avoidance velocity ``θ̇ᵃ_i = cos(π (θ_i − θ⁻_i) /
   (θ⁺_i − θ⁻_i))`` (eq 4.5; zero for continuous joints) is projected onto the kernel of ``J``
   (eqs 4.3, 4.4, 4.6) and added with gain ``p_N`` (eq 4.7): ``θ̇' = θ̇ + p_N θ̇ᴺ``.

Eq 4.6 sums the projections on the columns of the null-space matrix ``N``; we take ``N`` with
orthonormal columns (from the SVD of ``J``), for which that sum is ``N Nᵀ θ̇ᵃ``, and ``J θ̇ᴺ = 0``
up to round-off. Finally the whole joint velocity is scaled uniformly (direction kept) so that
no joint exceeds its velocity limit.

All functions are pure NumPy (plus RigidTransform for poses); no Drake systems.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform


@dataclass(frozen=True, kw_only=True)
class CartesianGains:
    kp_position: float = 3.0  # 1/s, linear velocity per metre of position error
    kp_rotation: float = 3.0  # 1/s, angular velocity per radian of rotation error
    max_linear_speed: float = 0.25  # m/s, bound on |v|
    max_angular_speed: float = 1.0  # rad/s, bound on |ω|
    damping: float = 0.01  # λ of the damped pseudo-inverse (m or rad)
    p_N: float = 1.5  # null-space joint-limit avoidance gain (eq 4.7), thesis: 1..2
    # rad (m): a joint this close to a position limit that the solution drives into it leaves
    # the Jacobian (see joint_velocity_command); None: never (the arm stalls at the limit)
    limit_margin: float | None = 0.01
    # add the target's twist (feedforward_twist) to the proportional term, so that a moving
    # target is followed without the v / kp lag; False: the proportional law alone
    feedforward: bool = True

    def __post_init__(self):
        for name in ("kp_position", "kp_rotation", "max_linear_speed", "max_angular_speed"):
            if not getattr(self, name) > 0:
                raise ValueError(f"CartesianGains.{name} must be > 0, got {getattr(self, name)}")
        for name in ("damping", "p_N"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"CartesianGains.{name} must be >= 0, got {getattr(self, name)}")
        if self.limit_margin is not None and not (0 <= self.limit_margin < 1):
            raise ValueError(
                f"CartesianGains.limit_margin: expected None or 0 ≤ margin < 1, "
                f"got {self.limit_margin}"
            )


def pose_error(X_WE: RigidTransform, X_WD: RigidTransform) -> np.ndarray:
    """Error [rotation (axis·angle, rad); position (m)] from E to the target D, in world."""
    R_err = X_WD.rotation().multiply(X_WE.rotation().inverse())
    aa = AngleAxis(R_err.matrix())
    e_rot = aa.axis() * aa.angle()
    e_pos = X_WD.translation() - X_WE.translation()
    return np.concatenate([e_rot, e_pos])


def feedforward_twist(
    X_WD_before: RigidTransform,
    X_WD: RigidTransform,
    dt: float,
    gains: CartesianGains = CartesianGains(),
) -> np.ndarray:
    """The target's twist [ω; v] (world frame, rad/s and m/s) from its pose ``dt`` s ago to
    now; zero when it moved faster than the speed bounds of ``gains`` allow (a jump to a new
    target, which the proportional term alone approaches)."""
    if not dt > 0:
        raise ValueError(f"dt: expected a time step > 0 s, got {dt!r}")
    V = pose_error(X_WD_before, X_WD) / dt
    if (
        np.linalg.norm(V[:3]) > gains.max_angular_speed
        or np.linalg.norm(V[3:]) > gains.max_linear_speed
    ):
        return np.zeros(6)
    return V


def bounded_twist(
    X_WE: RigidTransform,
    X_WD: RigidTransform,
    gains: CartesianGains = CartesianGains(),
    feedforward: np.ndarray | None = None,
) -> np.ndarray:
    """Cartesian position controller: twist V_WE = [ω; v] (rad/s, m/s) towards X_WD, plus the
    ``feedforward`` twist [ω; v] of a moving target (:func:`feedforward_twist`; None: none)."""
    e = pose_error(X_WE, X_WD)
    w = gains.kp_rotation * e[:3]
    v = gains.kp_position * e[3:]
    if feedforward is not None:
        w = w + np.asarray(feedforward[:3], dtype=float)
        v = v + np.asarray(feedforward[3:], dtype=float)
    nw, nv = np.linalg.norm(w), np.linalg.norm(v)
    if nw > gains.max_angular_speed:
        w *= gains.max_angular_speed / nw
    if nv > gains.max_linear_speed:
        v *= gains.max_linear_speed / nv
    return np.concatenate([w, v])


def damped_pseudo_inverse(J: np.ndarray, damping: float) -> np.ndarray:
    """``Jᵀ (J Jᵀ + λ² I)⁻¹`` (the plain pseudo-inverse for λ = 0 and full row rank)."""
    J = np.asarray(J, dtype=float)
    if damping == 0.0:
        return np.linalg.pinv(J)
    m = J.shape[0]
    return J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(m), np.eye(m))


def _check_limits(q, lower, upper):
    q = np.asarray(q, dtype=float)
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    if not (q.shape == lower.shape == upper.shape):
        raise ValueError(
            f"q, lower and upper must have the same shape, got {q.shape}, {lower.shape}, "
            f"{upper.shape}"
        )
    finite = np.isfinite(lower) & np.isfinite(upper)
    if np.any(upper[finite] <= lower[finite]):
        raise ValueError("joint limits: upper must exceed lower")
    return q, lower, upper, finite


def joint_limit_avoidance_velocity(q, lower, upper) -> np.ndarray:
    """Eq 4.5: ``cos(π (θ − θ⁻)/(θ⁺ − θ⁻))`` per joint; 0 where a limit is infinite."""
    q, lower, upper, finite = _check_limits(q, lower, upper)
    out = np.zeros_like(q)
    s = (q[finite] - lower[finite]) / (upper[finite] - lower[finite])
    out[finite] = np.cos(np.pi * np.clip(s, 0.0, 1.0))
    return out


def normalized_limit_distance(q, lower, upper) -> np.ndarray:
    """Per joint ``min(θ − θ⁻, θ⁺ − θ)/(θ⁺ − θ⁻)`` in [0, 0.5]; +inf for continuous joints."""
    q, lower, upper, finite = _check_limits(q, lower, upper)
    out = np.full_like(q, np.inf)
    rng = upper[finite] - lower[finite]
    out[finite] = np.minimum(q[finite] - lower[finite], upper[finite] - q[finite]) / rng
    return out


def nullspace_basis(J: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    """Orthonormal basis N (n × (n − rank)) of the kernel of J (eqs 4.3, 4.4)."""
    J = np.asarray(J, dtype=float)
    _, s, Vt = np.linalg.svd(J)
    tol = rtol * (s[0] if s.size else 1.0)
    rank = int(np.sum(s > tol))
    return Vt[rank:].T


def nullspace_velocity(J: np.ndarray, qdot_a: np.ndarray) -> np.ndarray:
    """Eq 4.6: ``Σ_j N_j (N_j · θ̇ᵃ)/|N_j|²`` = ``N Nᵀ θ̇ᵃ`` for orthonormal N."""
    N = nullspace_basis(J)
    qdot_a = np.asarray(qdot_a, dtype=float)
    if qdot_a.shape != (np.asarray(J).shape[1],):
        raise ValueError(f"qdot_a must have shape ({np.asarray(J).shape[1]},)")
    return N @ (N.T @ qdot_a)


def joint_velocity_command(
    J: np.ndarray,
    V: np.ndarray,
    q: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    velocity_limit: np.ndarray | float,
    gains: CartesianGains = CartesianGains(),
) -> np.ndarray:
    """Eqs 4.2 + 4.7: ``θ̇' = J⁺ V + p_N θ̇ᴺ``, uniformly scaled into the velocity limits.

    A joint within ``gains.limit_margin`` rad (or m) of a position limit that the solution would
    drive further into it is taken out of the Jacobian (its column zeroed) and the solution
    recomputed, until no active joint pushes into its limit: the other joints then carry the
    motion instead of the command stalling against the limit (the clipped integration would
    otherwise hold the arm short of a pose that is reachable within the limits)."""
    J = np.asarray(J, dtype=float)
    V = np.asarray(V, dtype=float)
    if J.ndim != 2 or J.shape[0] != 6 or V.shape != (6,):
        raise ValueError(f"J must be 6×n and V a 6-vector, got {J.shape} and {V.shape}")
    q, lower, upper, _ = _check_limits(q, lower, upper)
    avoid = joint_limit_avoidance_velocity(q, lower, upper) if gains.p_N > 0 else None
    active = np.ones(J.shape[1], dtype=bool)
    margin = -np.inf if gains.limit_margin is None else gains.limit_margin
    for _ in range(J.shape[1]):
        Ja = J * active
        qdot = damped_pseudo_inverse(Ja, gains.damping) @ V
        if avoid is not None:
            qdot = qdot + gains.p_N * nullspace_velocity(Ja, avoid * active)
        into = active & (
            ((q <= lower + margin) & (qdot < 0)) | ((q >= upper - margin) & (qdot > 0))
        )
        if not into.any():
            break
        active &= ~into
    vmax = np.broadcast_to(np.asarray(velocity_limit, dtype=float), qdot.shape)
    ratio = np.max(np.abs(qdot) / vmax)
    if ratio > 1.0:
        qdot = qdot / ratio
    return qdot
