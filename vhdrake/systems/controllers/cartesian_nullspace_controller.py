"""CartesianNullspaceController: target hand pose → arm joint commands (thesis §4.5.2)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, JacobianWrtVariable
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from vhdrake.control.cartesian import (
    CartesianGains,
    bounded_twist,
    feedforward_twist,
    joint_velocity_command,
)


class ArmKinematics:
    """Forward kinematics and the 6×n spatial Jacobian of one arm chain of a plant.

    ``joint_names`` are 1-DOF joints; ``frame`` is the end-effector frame E. Uses a scratch
    plant context of its own (not part of any diagram context).
    """

    def __init__(self, plant: MultibodyPlant, joint_names: Sequence[str], frame: Frame):
        if not plant.is_finalized():
            raise ValueError("plant must be finalized")
        self.plant = plant
        self.frame = frame
        joints = [plant.GetJointByName(n) for n in joint_names]
        for j in joints:
            if j.num_positions() != 1 or j.num_velocities() != 1:
                raise ValueError(f"joint {j.name()!r} is not a 1-DOF joint")
        self.names = list(joint_names)
        self.q_indices = np.array([j.position_start() for j in joints])
        self.v_indices = np.array([j.velocity_start() for j in joints])
        self.lower = np.array([j.position_lower_limits()[0] for j in joints])
        self.upper = np.array([j.position_upper_limits()[0] for j in joints])
        self.lower[self.lower < -1e10] = -np.inf
        self.upper[self.upper > 1e10] = np.inf
        self.velocity_limit = np.array([j.velocity_upper_limits()[0] for j in joints])
        self.context = plant.CreateDefaultContext()

    def set_positions(self, q_full: np.ndarray) -> None:
        self.plant.SetPositions(self.context, q_full)

    def pose(self) -> RigidTransform:
        return self.frame.CalcPoseInWorld(self.context)

    def jacobian(self) -> np.ndarray:
        """J (6 × n_arm) with rows [ω; v] of E's origin in world, w.r.t. the arm's v."""
        W = self.plant.world_frame()
        J = self.plant.CalcJacobianSpatialVelocity(
            self.context, JacobianWrtVariable.kV, self.frame, np.zeros(3), W, W
        )
        return J[:, self.v_indices]


class CartesianNullspaceController(LeafSystem):
    """Velocity-bounded Cartesian control of one 8-DOF arm with null-space joint-limit
    avoidance (eqs 4.2–4.7), producing set-points for PD-controlled joint actuators.

    ``joint_names`` are any 1-DOF joints of the chain (the 8 arm joints, optionally with the
    prismatic torso in front: then 9 joints and a 3-D null space).

    Every ``period`` seconds: the measured pose of the end-effector frame E (from the plant
    state) and ``X_WG_desired`` give a bounded twist (with ``gains.feedforward`` plus the target's
    twist since the previous update, so a moving target is tracked without lag), which the
    damped pseudo-inverse of the arm
    Jacobian turns into joint velocities, plus ``p_N`` × the projection of the joint-limit
    avoidance velocity onto the Jacobian's kernel; the velocities are scaled into the joints'
    velocity limits and integrated into a joint position command ``q_cmd`` (clipped to the
    position limits, and to within ``max_lead`` of the measured q as anti-windup when the hand
    is blocked). Because the error is measured, the integration removes the PD actuators'
    steady-state (gravity) error.

    Why PD-controlled actuators: Drake's SAP plant integrates joint PD actuators implicitly, so
    stiff position servos (like ARMAR-6's joint controllers) are stable at large time steps and
    cost almost nothing, and no inverse-dynamics model of the robot is needed in the loop. The
    desired state [q_cmd; v_cmd] feeds ``plant.get_desired_state_input_port(instance)`` (via
    the station's selection of the arm's actuators).

    Input ports:
        X_WG_desired: abstract RigidTransform, target pose of E in world (m).
        plant_state: vector [q; v] of the whole plant (rad, m, rad/s, m/s).
    Output ports:
        desired_state: vector [q_cmd (n, rad); v_cmd (n, rad/s)] for the arm joints in
            ``joint_names`` order.
        twist_command: vector [ω (rad/s); v (m/s)], the last commanded Cartesian twist.
    State:
        discrete: q_cmd (n, rad), v_cmd (n, rad/s), twist (6), initialised (1: 0 or 1), the
        target at the previous update (12: rotation matrix row-major, translation in m).
        Until the first update after initialisation q_cmd is the context's default (set
        with :meth:`set_initial_command` or the ``q_initial`` constructor argument).
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        joint_names: Sequence[str],
        frame: Frame,
        gains: CartesianGains | None = None,
        period: float = 0.01,
        q_initial: np.ndarray | None = None,
        max_lead: float = 0.15,
    ):
        super().__init__()
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period}")
        self._kin = ArmKinematics(plant, joint_names, frame)
        self._gains = CartesianGains() if gains is None else gains
        self._period = float(period)
        self._max_lead = float(max_lead)
        n = len(joint_names)
        self._n = n
        self._nx = plant.num_positions() + plant.num_velocities()
        self._nq = plant.num_positions()
        if q_initial is None:
            q_initial = plant.GetPositions(plant.CreateDefaultContext())[self._kin.q_indices]
        q_initial = np.asarray(q_initial, dtype=float)
        if q_initial.shape != (n,):
            raise ValueError(f"q_initial must have shape ({n},), got {q_initial.shape}")
        self._X_port = self.DeclareAbstractInputPort(
            "X_WG_desired", AbstractValue.Make(RigidTransform())
        )
        self._state_port = self.DeclareVectorInputPort("plant_state", self._nx)
        init = np.concatenate([q_initial, np.zeros(n), np.zeros(6), [0.0], np.zeros(12)])
        self._xd = self.DeclareDiscreteState(init)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self._desired_port = self.DeclareVectorOutputPort(
            "desired_state",
            BasicVector(2 * n),
            self._calc_desired,
            prerequisites_of_calc={self.xd_ticket()},
        )
        self._twist_port = self.DeclareVectorOutputPort(
            "twist_command",
            BasicVector(6),
            lambda ctx, out: out.SetFromVector(
                ctx.get_discrete_state(self._xd).value()[2 * n :][:6]
            ),
            prerequisites_of_calc={self.xd_ticket()},
        )

    # Accessors.
    def X_WG_desired_input_port(self):
        return self._X_port

    def plant_state_input_port(self):
        return self._state_port

    def desired_state_output_port(self):
        return self._desired_port

    def twist_command_output_port(self):
        return self._twist_port

    @property
    def kinematics(self) -> ArmKinematics:
        return self._kin

    def set_initial_command(self, context, q: np.ndarray) -> None:
        """Sets q_cmd (e.g. to the measured arm positions) in this system's context."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self._n,):
            raise ValueError(f"q must have shape ({self._n},), got {q.shape}")
        xd = context.get_mutable_discrete_state(self._xd)
        x = xd.value().copy()
        x[: self._n] = q
        x[self._n : 2 * self._n] = 0.0
        xd.SetFromVector(x)

    def _update(self, context, discrete_state):
        n = self._n
        x = context.get_discrete_state(self._xd).value().copy()
        plant_x = self._state_port.Eval(context)
        if plant_x.shape != (self._nx,):
            raise ValueError(f"plant_state must have size {self._nx}, got {plant_x.shape}")
        q_full = plant_x[: self._nq]
        X_WD = self._X_port.Eval(context)
        kin = self._kin
        kin.set_positions(q_full)
        q_meas = q_full[kin.q_indices]
        flag = 2 * n + 6
        ff = None
        if x[flag] < 0.5:  # first update: start commanding from the measured posture
            x[:n] = q_meas
            x[flag] = 1.0
        elif self._gains.feedforward:
            before = x[flag + 1 :]
            X_before = RigidTransform(RotationMatrix(before[:9].reshape(3, 3)), before[9:])
            ff = feedforward_twist(X_before, X_WD, self._period, self._gains)
        x[flag + 1 :] = np.concatenate([X_WD.rotation().matrix().ravel(), X_WD.translation()])
        V = bounded_twist(kin.pose(), X_WD, self._gains, ff)
        qdot = joint_velocity_command(
            kin.jacobian(), V, q_meas, kin.lower, kin.upper, kin.velocity_limit, self._gains
        )
        q_cmd = x[:n] + self._period * qdot
        q_cmd = np.clip(q_cmd, q_meas - self._max_lead, q_meas + self._max_lead)
        q_cmd = np.clip(q_cmd, kin.lower, kin.upper)
        x[:n] = q_cmd
        x[n : 2 * n] = qdot
        x[2 * n : 2 * n + 6] = V
        discrete_state.get_mutable_vector(self._xd).SetFromVector(x)
        return EventStatus.Succeeded()

    def _calc_desired(self, context, output):
        x = context.get_discrete_state(self._xd).value()
        output.SetFromVector(x[: 2 * self._n])
