"""TendonHandActuator: two tendon motors → generalized forces on the hand's 14 joints."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from vhdrake.control import tendon
from vhdrake.robot import armar6 as A


@dataclass(frozen=True, kw_only=True)
class TendonMotorParams:
    """Motor + tendon servo of one hand motor (SI units)."""

    servo_stiffness: float = 3000.0  # N/m, tension per m of tendon-length error (per chain)
    servo_integral: float = 15000.0  # N/(m·s), integral gain on the length error
    servo_damping: float = 5.0  # N·s/m, on the tendon shortening rate
    # N, motor force limit (shared by all chains of the motor). The thesis gives no figure; it
    # is set by what the hand must hold: the robot lifted a 1.2 kg aluminium profile (Table
    # 4.6), and with 96 N the side power grasp of a 6.6 cm training cylinder holds 1.2 kg but
    # not 2 kg; 48 N held 0.6 kg but not 0.9 kg (tests/test_label_validity.py).
    max_motor_force: float = 96.0
    no_load_speed: float = 0.06  # m/s, tendon speed of the unloaded motor
    stall_force: float = 120.0  # N, motor force at which the speed drops to 10 % (linear)

    def __post_init__(self):
        for name in (
            "servo_stiffness",
            "max_motor_force",
            "no_load_speed",
            "stall_force",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"TendonMotorParams.{name} must be > 0")
        for name in ("servo_integral", "servo_damping"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"TendonMotorParams.{name} must be >= 0")


class TendonHandActuator(LeafSystem):
    """The underactuated ARMAR-6 hand as forces (thesis §4.5.4, eqs 4.9–4.19, Table 4.4).

    Two motors: one pulls the four finger tendons through the TUAT/Karlsruhe mechanism (modelled
    as an ideal whiffletree: equal tension in all four fingers, motor travel = mean finger
    tendon shortening), the other pulls the thumb tendon. Per motor (period ``period``):

    * the motor's tendon reference ``r`` slews towards ``command × Σ L_0`` at the motor speed
      ``v = v_0 · max(0.1, 1 − F_motor / F_stall)`` (loaded motors are slower);
    * a stiff PI servo on the tendon-length error ``e = r − ΔL(θ)`` (ΔL from eq 4.13/4.16, the
      mean over the fingers) gives the tension ``F = clip(k e + k_i ∫e − c ΔL̇, 0, F_max /
      n_chains)``; a tendon cannot push (F ≥ 0) and the integral stops when F saturates.

    Each joint gets ``τ_i = F R_i(θ_i) − K_i (θ_i + θ_0,i)`` (eqs 4.9, 4.12, 4.14; positive
    closes), from :mod:`vhdrake.control.tendon`. Joint limits and contacts come from the plant,
    so a blocked proximal segment lets the medial and distal joints keep closing. Use a
    discrete (SAP) plant; the forces are explicit in the plant step.

    Input ports:
        finger_command: vector(1), finger tendon shortening, 0 (open) – 1 (closed).
        thumb_command: vector(1), thumb tendon shortening, 0 (open) – 1 (closed).
        plant_state: vector [q; v] of the whole plant (rad, rad/s).
    Output ports:
        generalized_force: vector(plant.num_velocities()), N·m on the hand joints, 0 elsewhere
            (connect to ``plant.get_applied_generalized_force_input_port()``).
        tendon_tension: vector(2) [finger tension per chain, thumb tension], N.
        tendon_state: vector(4) [finger closure, finger reference, thumb closure, thumb
            reference], fractions of the full travel.
    State:
        discrete (6): [finger reference r_f (m), finger integral (m·s), finger tension (N),
        thumb reference r_t (m), thumb integral (m·s), thumb tension (N)].
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        side: str = "right",
        period: float = 1e-3,
        finger_motor: TendonMotorParams | None = None,
        thumb_motor: TendonMotorParams | None = None,
        model_instance=None,
    ):
        super().__init__()
        if not plant.is_finalized():
            raise ValueError("plant must be finalized before building TendonHandActuator")
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period}")
        self._period = float(period)
        self._fm = finger_motor or TendonMotorParams()
        self._tm = thumb_motor or TendonMotorParams()
        self._nq = plant.num_positions()
        self._nv = plant.num_velocities()
        kw = {} if model_instance is None else {"model_instance": model_instance}

        def joints(names):
            js = [plant.GetJointByName(n, **kw) for n in names]
            return (
                np.array([j.position_start() for j in js]),
                np.array([j.velocity_start() for j in js]),
            )

        self._finger_params = [tendon.finger_params(f.lower()) for f in A.FINGER_NAMES]
        self._thumb_params = tendon.thumb_params()
        # The four fingers share one tendon/lever/spring parameter set (Table 4.4; only the
        # segment lengths differ), so their torques are evaluated in one batched call.
        pf = self._finger_params[0]
        for p in self._finger_params[1:]:
            same = (
                p.spring_stiffness == pf.spring_stiffness
                and p.spring_pretension == pf.spring_pretension
                and p.lever_open == pf.lever_open
                and p.joint_travel == pf.joint_travel
                and p.joint_max == pf.joint_max
            )
            if not same:
                raise ValueError("finger tendon parameters must be equal for all fingers")
        self._dldq_f = np.asarray(pf.joint_travel) / np.asarray(pf.joint_max)
        pt = self._thumb_params
        self._dldq_t = np.asarray(pt.joint_travel) / np.asarray(pt.joint_max)
        fq, fv = joints(A.finger_joint_names(side))
        self._fq, self._fv = fq.reshape(4, 3), fv.reshape(4, 3)
        self._tq, self._tv = joints(A.thumb_joint_names(side))
        self._finger_cmd = self.DeclareVectorInputPort("finger_command", 1)
        self._thumb_cmd = self.DeclareVectorInputPort("thumb_command", 1)
        self._state_port = self.DeclareVectorInputPort("plant_state", self._nq + self._nv)
        self._xd = self.DeclareDiscreteState(6)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self._force_port = self.DeclareVectorOutputPort(
            "generalized_force",
            BasicVector(self._nv),
            self._calc_force,
            prerequisites_of_calc={self._state_port.ticket(), self.xd_ticket()},
        )
        self._tension_port = self.DeclareVectorOutputPort(
            "tendon_tension",
            BasicVector(2),
            self._calc_tension,
            prerequisites_of_calc={self._state_port.ticket(), self.xd_ticket()},
        )
        self._tstate_port = self.DeclareVectorOutputPort(
            "tendon_state",
            BasicVector(4),
            self._calc_tendon_state,
            prerequisites_of_calc={self._state_port.ticket(), self.xd_ticket()},
        )

    # Accessors.
    def finger_command_input_port(self):
        return self._finger_cmd

    def thumb_command_input_port(self):
        return self._thumb_cmd

    def plant_state_input_port(self):
        return self._state_port

    def generalized_force_output_port(self):
        return self._force_port

    def tendon_tension_output_port(self):
        return self._tension_port

    def tendon_state_output_port(self):
        return self._tstate_port

    @property
    def finger_params(self) -> list[tendon.TendonParams]:
        return list(self._finger_params)

    @property
    def thumb_params(self) -> tendon.TendonParams:
        return self._thumb_params

    @property
    def finger_motor(self) -> TendonMotorParams:
        return self._fm

    @property
    def thumb_motor(self) -> TendonMotorParams:
        return self._tm

    # Tendon kinematics from the plant state.
    def _tendons(self, x):
        q, v = x[: self._nq], x[self._nq :]
        th_f = np.clip(q[self._fq], 0.0, np.pi / 2)  # (4, 3)
        th_t = np.clip(q[self._tq], 0.0, np.pi / 2)
        L_f = float((th_f @ self._dldq_f).sum()) / 4.0
        Ld_f = float((v[self._fv] @ self._dldq_f).sum()) / 4.0
        L_t = float(th_t @ self._dldq_t)
        Ld_t = float(v[self._tv] @ self._dldq_t)
        return th_f, th_t, L_f, Ld_f, L_t, Ld_t

    @staticmethod
    def _command(port, context):
        c = float(port.Eval(context)[0])
        if not np.isfinite(c) or c < -1e-9 or c > 1 + 1e-9:
            raise ValueError(f"{port.get_name()} must be in [0, 1], got {c}")
        return min(max(c, 0.0), 1.0)

    @staticmethod
    def _servo(m: TendonMotorParams, n_chains, r, integ, L, Ld):
        e = r - L
        f_max = m.max_motor_force / n_chains
        raw = m.servo_stiffness * e + m.servo_integral * integ - m.servo_damping * Ld
        return min(max(raw, 0.0), f_max), e, raw

    def _motor_step(self, m, p, cmd, r, integ, L, Ld):
        dt = self._period
        F, e, raw = self._servo(m, p.n_chains, r, integ, L, Ld)
        f_max = m.max_motor_force / p.n_chains
        # Conditional integration (anti-windup): stop when saturated in the error's direction.
        if not ((raw >= f_max and e > 0) or (raw <= 0 and e < 0)):
            integ = integ + dt * e
        speed = m.no_load_speed * max(0.1, 1.0 - p.n_chains * F / m.stall_force)
        target = cmd * p.total_travel
        r = r + min(max(target - r, -speed * dt), speed * dt)
        F, _, _ = self._servo(m, p.n_chains, r, integ, L, Ld)
        return r, integ, F

    def _update(self, context, discrete_state):
        x = self._state_port.Eval(context)
        s = context.get_discrete_state(self._xd).value().copy()
        _, _, L_f, Ld_f, L_t, Ld_t = self._tendons(x)
        cf = self._command(self._finger_cmd, context)
        ct = self._command(self._thumb_cmd, context)
        s[0], s[1], s[2] = self._motor_step(
            self._fm, self._finger_params[0], cf, s[0], s[1], L_f, Ld_f
        )
        s[3], s[4], s[5] = self._motor_step(self._tm, self._thumb_params, ct, s[3], s[4], L_t, Ld_t)
        discrete_state.get_mutable_vector(self._xd).SetFromVector(s)
        return EventStatus.Succeeded()

    def _tensions(self, context):
        x = self._state_port.Eval(context)
        s = context.get_discrete_state(self._xd).value()
        th_f, th_t, L_f, Ld_f, L_t, Ld_t = self._tendons(x)
        F_f, _, _ = self._servo(self._fm, 4, s[0], s[1], L_f, Ld_f)
        F_t, _, _ = self._servo(self._tm, 1, s[3], s[4], L_t, Ld_t)
        return th_f, th_t, F_f, F_t, L_f, L_t, s

    def _calc_force(self, context, output):
        th_f, th_t, F_f, F_t, *_ = self._tensions(context)
        tau = np.zeros(self._nv)
        tau[self._fv] = tendon.joint_torques(F_f, th_f, self._finger_params[0])
        tau[self._tv] = tendon.joint_torques(F_t, th_t, self._thumb_params)
        output.SetFromVector(tau)

    def _calc_tension(self, context, output):
        _, _, F_f, F_t, *_ = self._tensions(context)
        output.SetFromVector([F_f, F_t])

    def _calc_tendon_state(self, context, output):
        *_, L_f, L_t, s = self._tensions(context)
        Tf = self._finger_params[0].total_travel
        Tt = self._thumb_params.total_travel
        output.SetFromVector([L_f / Tf, s[0] / Tf, L_t / Tt, s[3] / Tt])
