"""FingertipKinematics: a free fingertip in velocity mode, the body of the exploration diagram."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import BasicVector, Context, LeafSystem
from scipy.spatial.transform import Rotation

FINGERTIP_STATE_SIZE = 9  # [q_WF (w, x, y, z), p_WF (3), distance m, rotation rad]


def _rotation_matrix(wxyz: np.ndarray) -> np.ndarray:
    """R_WF (3, 3) of a (not necessarily unit) quaternion stored as (w, x, y, z)."""
    return Rotation.from_quat(wxyz, scalar_first=True).as_matrix()


class FingertipKinematics(LeafSystem):
    """A free fingertip in velocity mode: integrates a commanded spatial velocity.

    Input ports:
        V_WF: vector (6,) [ω_WF rad/s, v_WF m/s] in W.
    Output ports:
        q: vector (7,) [quaternion (w, x, y, z), p_WF m] — a free body's plant positions.
        X_WF: ``RigidTransform`` of the fingertip frame F in W.
        odometry: vector (2,) [path length m, accumulated rotation rad].
    State: discrete (9,) [quaternion, p_WF, path length, rotation], updated every ``period`` s
    by explicit Euler on positions and the exact exponential on rotations.
    """

    def __init__(self, period: float = 0.005):
        super().__init__()
        if not (np.isfinite(period) and period > 0):
            raise ValueError(f"period: expected a positive period in s, got {period}")
        self._period = period
        self._V_port = self.DeclareVectorInputPort("V_WF", 6)
        x0 = np.zeros(FINGERTIP_STATE_SIZE)
        x0[0] = 1.0
        self._state_index = self.DeclareDiscreteState(BasicVector(x0))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        ticket = {self.xd_ticket()}
        self._q_port = self.DeclareVectorOutputPort(
            "q", 7, self._calc_q, prerequisites_of_calc=ticket
        )
        self._X_port = self.DeclareAbstractOutputPort(
            "X_WF",
            lambda: AbstractValue.Make(RigidTransform()),
            self._calc_X,
            prerequisites_of_calc=ticket,
        )
        self._odometry_port = self.DeclareVectorOutputPort(
            "odometry", 2, self._calc_odometry, prerequisites_of_calc=ticket
        )

    def V_WF_input_port(self):
        return self._V_port

    def q_output_port(self):
        return self._q_port

    def X_WF_output_port(self):
        return self._X_port

    def odometry_output_port(self):
        return self._odometry_port

    def set_pose(self, context: Context, X_WF: RigidTransform) -> None:
        """Place the fingertip at ``X_WF`` and zero the odometry."""
        x = np.zeros(FINGERTIP_STATE_SIZE)
        x[:4] = X_WF.rotation().ToQuaternion().wxyz()
        x[4:7] = X_WF.translation()
        context.SetDiscreteState(self._state_index, x)

    def _update(self, context: Context, discrete_state) -> None:
        x = np.array(context.get_discrete_state(self._state_index).value())
        V = np.asarray(self._V_port.Eval(context), dtype=np.float64)
        if not np.all(np.isfinite(V)):
            raise ValueError(f"V_WF: expected 6 finite numbers, got {V}")
        w, v = V[:3], V[3:]
        dt = self._period
        R = Rotation.from_rotvec(w * dt).as_matrix() @ _rotation_matrix(x[:4])
        x[:4] = RotationMatrix(R).ToQuaternion().wxyz()
        x[4:7] += v * dt
        x[7] += float(np.linalg.norm(v)) * dt
        x[8] += float(np.linalg.norm(w)) * dt
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(x)

    def _calc_q(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._state_index).value()[:7])

    def _calc_X(self, context: Context, output: AbstractValue) -> None:
        x = context.get_discrete_state(self._state_index).value()
        output.set_value(RigidTransform(RotationMatrix(_rotation_matrix(x[:4])), x[4:7]))

    def _calc_odometry(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._state_index).value()[7:9])
