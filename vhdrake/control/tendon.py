"""Tendon model of the underactuated ARMAR-6 hand (thesis §4.5.4, eqs 4.9–4.19, Table 4.4).

One tendon runs through a chain of revolute joints (a finger: proximal, medial, distal; the
thumb: two joints). Pulling the tendon by ``ΔL`` closes the joints against torsion springs; the
tension ``F`` is the same all along the tendon (eq 4.10, friction neglected).

Per joint ``i`` (angles in rad, lengths in m, torques in N·m, forces in N):

* lever arm (eq 4.12): ``R_i(θ) = √2 R_0,i sin(π/4 + θ/2)``, so ``R_i(0) = R_0,i`` and
  ``R_i(π/2) = √2 R_0,i`` as the text and Table 4.4 state (7.5 mm → 10.6 mm). The printed
  eq 4.12 has ``sin(π/2 + θ/2)``, which gives the reverse (10.6 mm open, 7.5 mm closed) and
  contradicts both; we follow the text and the table.
* tendon shortening taken up by the joint, linearised (eq 4.13): ``ΔL_i = L_0,i θ_i / θ_max,i``
  with ``θ_max = π/2`` (the joint range 0–90°); the total is ``ΔL = Σ ΔL_i`` (eqs 4.15, 4.16).
* torsion spring with pretension (eq 4.14): ``M_spring,i = K_i (θ_i + θ_0,i)``, opening.
* net joint torque (eq 4.9 minus the spring): ``τ_i = F R_i(θ_i) − K_i (θ_i + θ_0,i)``.
  Sign convention: **positive torque closes** the joint (increases θ); θ = 0 is open.

Quasi-static free closing (eqs 4.16–4.18): for a commanded shortening ``s ∈ [0, 1]`` (fraction of
the full travel ``Σ L_0,i``; 0 = open, 1 = closed, the "tendon %" of thesis Fig 4.20) every free
joint balances ``F = K_i (θ_i + θ_0,i) / R_i(θ_i)`` at one common tension ``F`` and the joint
shortenings add up to ``s Σ L_0,i``. Instead of minimising eq 4.19 with NLopt we solve it exactly:
each joint's balance angle ``θ_i(F)`` is monotone in ``F`` (checked for the parameters), so a
scalar root find in ``F`` (``scipy.optimize.brentq``) on ``Σ ΔL_i(θ_i(F)) = s Σ L_0,i`` gives the
unique solution. Joints leave their open stop one after another as ``F`` exceeds their
pretension tension ``K_i θ_0,i / R_0,i``, and stop at the closed limit or at an obstacle
(``blocked={joint: angle}``), after which the remaining joints take up the tendon (the adaptive
wrapping of underactuated hands). A motor force limit (``max_motor_force``) caps the tension.

The finger motor pulls ``n_chains = 4`` finger tendons through the TUAT/Karlsruhe mechanism
(ideal: equal tension in each), the thumb motor one tendon, so the motor force is
``n_chains · F``. Under a position command both chains reach the same closure fraction; the
thumb "closing much faster" (§4.5.4: the finger motor pulls 12 joints, the thumb motor 2) shows
in this model as the 4× larger motor force the fingers need for the same command: with equal
motor force limits the thumb is ahead (see ``quasi_static_closing(..., max_motor_force=...)``).

Public API (joint arrays have the chain's joint count ``n`` as their last axis, proximal first):

* ``TendonParams`` (frozen), ``finger_params(finger="middle")``, ``thumb_params()``
* ``lever_arms(theta, p)`` → m; ``tendon_length(theta, p)`` → m (total shortening ΔL);
  ``closure_fraction(theta, p)`` → ΔL / Σ L_0
* ``spring_torques(theta, p)`` → N·m (opening); ``balance_tension(theta, p)`` → N per joint
* ``joint_torques(tension, theta, p)`` → N·m (positive closes)
* ``solve_quasi_static(shortening, p, blocked=None, max_motor_force=None)`` →
  ``QuasiStaticState`` (theta, tension, motor_force, ...); ``quasi_static_closing(...)`` → theta

Table 4.4 prints the spring constants as "0.67 N mm" / "0.82 N mm" without an angle unit; the
spring part numbers are catalogue torsion springs, whose rates are given per degree, so we read
them as N·mm/° (0.67 N·mm/° = 0.0384 N·m/rad). The quasi-static angles depend only on ratios of
the K_i, so this choice scales tensions and torques but not the closing curves. The thesis gives
no thumb parameters; ``thumb_params`` uses the finger's proximal and distal joint parameters with
the ARMAR-6 model's thumb segment lengths 44/45 mm (:data:`vhdrake.robot.armar6.THUMB_SEGMENTS`):
an assumption.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from vhdrake.robot import armar6 as A

_DEG = math.pi / 180.0
_NMM_PER_DEG = 1e-3 / _DEG  # 1 N·mm/° in N·m/rad

# Segment lengths proximal/medial/distal in m, those of the ARMAR-6 model (Table 4.4 lists the
# middle finger's).
_FINGER_SEGMENTS = {name.lower(): A.FINGER_SEGMENTS[name] for name in A.FINGER_NAMES}


def _as_tuple(name: str, value, n: int | None = None) -> tuple[float, ...]:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.size == 0 or not np.all(np.isfinite(arr)):
        raise ValueError(f"TendonParams.{name}: expected finite numbers, got {value!r}")
    if n is not None and arr.size != n:
        raise ValueError(
            f"TendonParams.{name}: expected {n} values (one per joint), got {arr.size}"
        )
    return tuple(float(x) for x in arr)


@dataclass(frozen=True, kw_only=True)
class TendonParams:
    """Physical parameters of one tendon chain (one finger, or the thumb). SI units.

    All per-joint tuples are ordered proximal → distal and have the same length ``n``.
    """

    name: str
    spring_stiffness: tuple[float, ...]  # K_i, torsion spring rate, N·m/rad (> 0)
    spring_pretension: tuple[float, ...]  # θ_0,i, spring pre-load angle at θ = 0, rad (≥ 0)
    lever_open: tuple[float, ...]  # R_0,i, tendon lever arm at θ = 0, m (> 0)
    joint_travel: tuple[float, ...]  # L_0,i, tendon shortening that closes joint i fully, m
    joint_max: tuple[float, ...] = ()  # θ_max,i, closed joint limit, rad (default π/2 each)
    segment_lengths: tuple[float, ...] = ()  # S_i, link lengths for kinematics, m (optional)
    n_chains: int = 1  # tendon chains pulled in parallel by the motor (4 fingers, 1 thumb)
    _n: int = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        k = _as_tuple("spring_stiffness", self.spring_stiffness)
        n = len(k)
        values = {
            "spring_stiffness": k,
            "spring_pretension": _as_tuple("spring_pretension", self.spring_pretension, n),
            "lever_open": _as_tuple("lever_open", self.lever_open, n),
            "joint_travel": _as_tuple("joint_travel", self.joint_travel, n),
            "joint_max": _as_tuple("joint_max", self.joint_max or (math.pi / 2,) * n, n),
        }
        if self.segment_lengths:
            values["segment_lengths"] = _as_tuple("segment_lengths", self.segment_lengths, n)
        for name in ("spring_stiffness", "lever_open", "joint_travel", "joint_max"):
            if min(values[name]) <= 0.0:
                raise ValueError(f"TendonParams.{name}: expected values > 0, got {values[name]}")
        if min(values["spring_pretension"]) < 0.0:
            raise ValueError(
                f"TendonParams.spring_pretension: expected values ≥ 0 rad, "
                f"got {values['spring_pretension']}"
            )
        if max(values["joint_max"]) > math.pi:
            raise ValueError(f"TendonParams.joint_max: expected ≤ π rad, got {values['joint_max']}")
        if not isinstance(self.n_chains, int | np.integer) or self.n_chains < 1:
            raise ValueError(f"TendonParams.n_chains: expected an integer ≥ 1, got {self.n_chains}")
        for name, value in values.items():
            object.__setattr__(self, name, value)
        object.__setattr__(self, "n_chains", int(self.n_chains))
        object.__setattr__(self, "_n", n)
        # A unique quasi-static solution needs each joint's balance tension to grow with θ.
        grid = np.linspace(0.0, 1.0, 201)[:, None] * np.asarray(values["joint_max"])
        if np.any(np.diff(balance_tension(grid, self), axis=0) <= 0.0):
            raise ValueError(
                "TendonParams: the balance tension K(θ+θ0)/R(θ) must increase with θ on "
                "[0, joint_max] for every joint (unique closing); these parameters break it"
            )

    @property
    def n_joints(self) -> int:
        """Number of joints in the chain."""
        return self._n

    @property
    def total_travel(self) -> float:
        """Full tendon travel Σ L_0,i from open to closed, m."""
        return float(sum(self.joint_travel))


def finger_params(finger: str = "middle") -> TendonParams:
    """Table 4.4 parameters for one ARMAR-6 finger (proximal, medial, distal); ``n_chains = 4``.

    ``finger`` (index, middle, ring, pinky) only selects the segment lengths (those of the
    ARMAR-6 model, :data:`vhdrake.robot.armar6.FINGER_SEGMENTS`); the tendon, lever and spring
    parameters are the same for all four.
    """
    if finger not in _FINGER_SEGMENTS:
        raise ValueError(f"finger: expected one of {sorted(_FINGER_SEGMENTS)}, got {finger!r}")
    return TendonParams(
        name=f"finger_{finger}",
        spring_stiffness=(0.67 * _NMM_PER_DEG, 0.82 * _NMM_PER_DEG, 0.82 * _NMM_PER_DEG),
        spring_pretension=(30 * _DEG, 30 * _DEG, 35 * _DEG),
        lever_open=(7.5e-3, 7.5e-3, 7.5e-3),
        joint_travel=(15e-3, 15e-3, 15e-3),
        segment_lengths=_FINGER_SEGMENTS[finger],
        n_chains=4,
    )


def thumb_params() -> TendonParams:
    """ARMAR-6 thumb (2 joints, own motor, ``n_chains = 1``).

    The thesis gives no thumb table: we assume the finger's proximal and distal joint
    parameters (Table 4.4) and the ARMAR-6 model's thumb segment lengths 44/45 mm.
    """
    return TendonParams(
        name="thumb",
        spring_stiffness=(0.67 * _NMM_PER_DEG, 0.82 * _NMM_PER_DEG),
        spring_pretension=(30 * _DEG, 35 * _DEG),
        lever_open=(7.5e-3, 7.5e-3),
        joint_travel=(15e-3, 15e-3),
        segment_lengths=A.THUMB_SEGMENTS,
        n_chains=1,
    )


def _theta(theta, p: TendonParams) -> np.ndarray:
    arr = np.asarray(theta, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != p.n_joints:
        raise ValueError(
            f"theta: expected an array whose last axis has {p.n_joints} joint angles (rad) "
            f"for {p.name!r}, got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"theta: expected finite joint angles (rad), got {theta!r}")
    return arr


def lever_arms(theta, p: TendonParams) -> np.ndarray:
    """Effective tendon lever arm R_i(θ_i) = √2 R_0,i sin(π/4 + θ_i/2) (eq 4.12, see module), m."""
    th = _theta(theta, p)
    return math.sqrt(2.0) * np.asarray(p.lever_open) * np.sin(math.pi / 4 + 0.5 * th)


def tendon_length(theta, p: TendonParams) -> np.ndarray:
    """Total tendon shortening ΔL = Σ L_0,i θ_i / θ_max,i (eqs 4.13, 4.16), m."""
    th = _theta(theta, p)
    return np.sum(np.asarray(p.joint_travel) * th / np.asarray(p.joint_max), axis=-1)


def closure_fraction(theta, p: TendonParams) -> np.ndarray:
    """Tendon shortening as a fraction of the full travel (0 open, 1 closed): the command."""
    return tendon_length(theta, p) / p.total_travel


def spring_torques(theta, p: TendonParams) -> np.ndarray:
    """Torsion spring torque magnitudes K_i (θ_i + θ_0,i) (eq 4.14), N·m; they act to open."""
    th = _theta(theta, p)
    return np.asarray(p.spring_stiffness) * (th + np.asarray(p.spring_pretension))


def balance_tension(theta, p: TendonParams) -> np.ndarray:
    """Tension holding each joint at θ_i against its spring, K_i (θ_i+θ_0,i) / R_i(θ_i), N."""
    return spring_torques(theta, p) / lever_arms(theta, p)


def joint_torques(tension, theta, p: TendonParams) -> np.ndarray:
    """Net joint torques τ_i = F R_i(θ_i) − K_i (θ_i + θ_0,i), N·m; positive closes.

    ``tension`` is the tendon force F in N (≥ 0: a tendon cannot push), a scalar or an array
    broadcastable to ``theta[..., 0]``. Joint limits and contacts are not included.
    """
    th = _theta(theta, p)
    f = np.asarray(tension, dtype=float)
    if not np.all(np.isfinite(f)) or np.any(f < 0.0):
        raise ValueError(f"tension: expected finite tendon forces ≥ 0 N, got {tension!r}")
    return f[..., None] * lever_arms(th, p) - spring_torques(th, p)


@dataclass(frozen=True)
class QuasiStaticState:
    """Quasi-static equilibrium of one chain (see ``solve_quasi_static``)."""

    theta: np.ndarray  # joint angles, rad, shape (n,)
    tension: float  # tendon tension F, N (0 when slack)
    motor_force: float  # n_chains · F, N
    shortening: float  # tendon shortening actually reached, fraction of total travel
    upper_bounds: np.ndarray  # per-joint closing bound used (limit or obstacle), rad
    force_limited: bool  # True if max_motor_force capped the tension below the demand
    saturated: bool  # True if every joint sits on its bound (command beyond reach)


def _check_shortening(shortening) -> float:
    try:
        s = float(shortening)
    except (TypeError, ValueError):
        raise ValueError(f"shortening: expected a number in [0, 1], got {shortening!r}") from None
    if not (math.isfinite(s) and 0.0 <= s <= 1.0):
        raise ValueError(f"shortening: expected a fraction in [0, 1] (0 open, 1 closed), got {s}")
    return s


def _upper_bounds(blocked: Mapping[int, float] | None, p: TendonParams) -> np.ndarray:
    ub = np.asarray(p.joint_max, dtype=float).copy()
    if blocked is None:
        return ub
    if not isinstance(blocked, Mapping):
        raise ValueError(
            f"blocked: expected a mapping {{joint index: angle (rad)}}, got {blocked!r}"
        )
    for joint, angle in blocked.items():
        if not isinstance(joint, int | np.integer) or not 0 <= joint < p.n_joints:
            raise ValueError(
                f"blocked: joint index must be an integer in [0, {p.n_joints - 1}] for "
                f"{p.name!r}, got {joint!r}"
            )
        try:
            a = float(angle)
        except (TypeError, ValueError):
            a = math.nan
        if not (math.isfinite(a) and 0.0 <= a <= p.joint_max[joint]):
            raise ValueError(
                f"blocked[{joint}]: expected an angle in [0, {p.joint_max[joint]:.4f}] rad, "
                f"got {angle!r}"
            )
        ub[joint] = min(ub[joint], a)
    return ub


def _balance_angle(tension: float, ub: np.ndarray, p: TendonParams) -> np.ndarray:
    """θ_i(F): each joint's angle at tension F, clipped to [0, ub_i] (balance tension monotone)."""
    theta = np.empty(p.n_joints)
    for i in range(p.n_joints):

        def residual(x, i=i):
            th = np.zeros(p.n_joints)
            th[i] = x
            return balance_tension(th, p)[i] - tension

        if residual(0.0) >= 0.0:
            theta[i] = 0.0
        elif residual(ub[i]) <= 0.0:
            theta[i] = ub[i]
        else:
            theta[i] = brentq(residual, 0.0, ub[i], xtol=1e-13, rtol=1e-14)
    return theta


def solve_quasi_static(
    shortening,
    p: TendonParams,
    blocked: Mapping[int, float] | None = None,
    max_motor_force: float | None = None,
) -> QuasiStaticState:
    """Quasi-static free closing (eqs 4.16–4.18) for a commanded tendon shortening.

    Args:
        shortening: commanded shortening as a fraction of ``p.total_travel`` (0 open, 1 closed).
        p: chain parameters.
        blocked: ``{joint index: angle}`` — an obstacle stops joint ``i`` from closing beyond
            ``angle`` (rad); the other joints keep closing. Opening is unaffected.
        max_motor_force: motor force limit in N (None = unlimited); the tendon tension is then at
            most ``max_motor_force / p.n_chains`` and the chain may stop short of the command.

    Returns:
        The equilibrium: free joints satisfy ``joint_torques(tension, theta) = 0``; joints on the
        open stop have ``τ ≤ 0``, joints on their bound ``τ ≥ 0`` (the stop/obstacle holds them).
    """
    s = _check_shortening(shortening)
    ub = _upper_bounds(blocked, p)
    f_cap = math.inf
    if max_motor_force is not None:
        f_cap = float(max_motor_force)
        if not (f_cap >= 0.0):
            raise ValueError(f"max_motor_force: expected a force ≥ 0 N, got {max_motor_force!r}")
        f_cap /= p.n_chains
    target = s * p.total_travel
    reachable = float(tendon_length(ub, p))
    zero = np.zeros(p.n_joints)
    f_start = float(np.min(balance_tension(zero, p)))  # first joint leaves its open stop
    f_full = float(np.max(balance_tension(ub, p)))  # every joint on its bound

    def state(theta, tension, force_limited):
        sat = bool(np.all(theta >= ub - 1e-12))
        return QuasiStaticState(
            theta=theta,
            tension=float(tension),
            motor_force=float(tension) * p.n_chains,
            shortening=float(tendon_length(theta, p)) / p.total_travel,
            upper_bounds=ub,
            force_limited=force_limited,
            saturated=sat,
        )

    if target <= 0.0:
        return state(zero, 0.0, False)
    if target >= reachable - 1e-15:
        # Command at or beyond what the bounds allow: every joint on its bound.
        tension = max(f_full, f_start)
        if tension > f_cap:
            theta = _balance_angle(f_cap, ub, p)
            return state(theta, f_cap, True)
        return state(ub.copy(), tension, False)

    def length_error(tension):
        return float(tendon_length(_balance_angle(tension, ub, p), p)) - target

    tension = brentq(length_error, f_start, f_full, xtol=1e-14, rtol=1e-14)
    if tension > f_cap:
        return state(_balance_angle(f_cap, ub, p), f_cap, True)
    return state(_balance_angle(tension, ub, p), tension, False)


def quasi_static_closing(
    shortening,
    p: TendonParams,
    blocked: Mapping[int, float] | None = None,
    max_motor_force: float | None = None,
) -> np.ndarray:
    """Joint angles (rad, shape (n,)) of the quasi-static closing; see ``solve_quasi_static``."""
    return solve_quasi_static(shortening, p, blocked=blocked, max_motor_force=max_motor_force).theta
