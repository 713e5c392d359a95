"""Wrist 6-axis force/torque sensor from a weld joint's reaction force."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, Joint
from pydrake.systems.framework import BasicVector, Context, LeafSystem, NumericParameterIndex

from vhdrake.systems import seed_parameter

WRENCH_SIZE = 6
FORCE = slice(0, 3)  # wrench[FORCE] is the force [N]
TORQUE = slice(3, 6)  # wrench[TORQUE] is the torque [N·m]


class WristForceTorqueSensor(LeafSystem):
    """Emulated 6-axis F/T sensor at a weld joint (the wrist flange of ARMAR-6).

    The sensor measures the wrench that the distal side (the hand, the weld's child body C)
    exerts on the proximal side (the arm) at the sensor frame S, expressed in S. With the hand
    hanging still it reads the hand's weight, pointing along gravity. The reading is computed
    from the plant's reaction forces ``F_CJc_Jc`` (the force on C at the child joint frame Jc):
    ``F_S_S = -(F_CJc shifted to S), expressed in S``; S must be fixed to the child body.

    Optional bias (constant) and zero-mean Gaussian noise are added. The noise is held for
    ``1/noise_rate_hz`` seconds and is a deterministic function of (seed, sample index), so
    runs are reproducible without hidden state. The seed is a numeric parameter of the context
    (default ``default_seed``; :meth:`set_seed` changes it), so one system runs any seed.

    Input ports:
        reaction_forces: abstract ``list[SpatialForce]`` (the plant's
            ``get_reaction_forces_output_port()``), indexed by JointIndex, N and N·m.
    Output ports:
        wrench: 6-vector [fx, fy, fz, tx, ty, tz] of F_S_S, N and N·m (see FORCE, TORQUE).
    State:
        none.
    Parameters:
        seed: one value, a non-negative integer (stored as a float).

    Note: with a discrete plant the reaction forces lag one step and read zero before the
    first step.
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        weld_joint: Joint,
        sensor_frame: Frame | None = None,
        bias: np.ndarray | None = None,
        noise_std: np.ndarray | float | None = None,
        noise_rate_hz: float = 1000.0,
        default_seed: int = 0,
    ):
        super().__init__()
        if not plant.is_finalized():
            raise ValueError("plant must be finalized before building WristForceTorqueSensor")
        if weld_joint.num_velocities() != 0:
            raise ValueError(f"weld_joint {weld_joint.name()!r} must be a weld joint")
        Jc = weld_joint.frame_on_child()
        S = Jc if sensor_frame is None else sensor_frame
        if S.body().index() != Jc.body().index():
            raise ValueError(
                f"sensor_frame {S.name()!r} must be fixed to the weld's child body "
                f"{Jc.body().name()!r}"
            )
        ctx = plant.CreateDefaultContext()
        X_JcS = S.CalcPose(ctx, Jc) if sensor_frame is not None else RigidTransform()
        self._X_JcS = X_JcS
        self._joint_index = int(weld_joint.index())
        self._bias = self._six("bias", bias)
        self._noise_std = self._six("noise_std", noise_std)
        if noise_rate_hz <= 0:
            raise ValueError(f"noise_rate_hz must be > 0, got {noise_rate_hz}")
        self._noise_rate = float(noise_rate_hz)
        self._seed_index = seed_parameter.declare_seed_parameter(self, default_seed)
        self._reaction_port = self.DeclareAbstractInputPort(
            "reaction_forces", AbstractValue.Make([SpatialForce()])
        )
        self._wrench_port = self.DeclareVectorOutputPort(
            "wrench",
            BasicVector(WRENCH_SIZE),
            self._calc_wrench,
            prerequisites_of_calc={
                self._reaction_port.ticket(),
                self.time_ticket(),
                self.numeric_parameter_ticket(NumericParameterIndex(self._seed_index)),
            },
        )

    @staticmethod
    def _six(name, value):
        if value is None:
            return np.zeros(WRENCH_SIZE)
        v = np.broadcast_to(np.asarray(value, dtype=float), (WRENCH_SIZE,)).copy()
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{name} must be finite, got {value}")
        if name == "noise_std" and np.any(v < 0):
            raise ValueError(f"noise_std must be >= 0, got {value}")
        return v

    def reaction_forces_input_port(self):
        return self._reaction_port

    def wrench_output_port(self):
        return self._wrench_port

    def set_seed(self, context: Context, seed: int) -> None:
        """Sets the noise seed (a non-negative integer) in this system's ``context``."""
        seed_parameter.set_seed(context, self._seed_index, seed)

    def seed(self, context: Context) -> int:
        """The noise seed in this system's ``context``."""
        return seed_parameter.get_seed(context, self._seed_index)

    def true_wrench(self, F_CJc_Jc: SpatialForce) -> np.ndarray:
        """Noise-free reading [f; tau] in S from the weld reaction ``F_CJc_Jc``."""
        p_JcS_Jc = self._X_JcS.translation()
        F_CS_Jc = F_CJc_Jc.Shift(p_JcS_Jc)
        R_SJc = self._X_JcS.rotation().inverse()
        f = -(R_SJc @ F_CS_Jc.translational())
        tau = -(R_SJc @ F_CS_Jc.rotational())
        return np.concatenate([f, tau])

    def _calc_wrench(self, context, output):
        forces = self._reaction_port.Eval(context)
        if len(forces) <= self._joint_index:
            raise RuntimeError(
                "reaction_forces input has fewer entries than the plant's joints; connect "
                "plant.get_reaction_forces_output_port()"
            )
        w = self.true_wrench(forces[self._joint_index]) + self._bias
        if np.any(self._noise_std > 0):
            k = int(np.floor(context.get_time() * self._noise_rate + 1e-9))
            rng = np.random.default_rng([self.seed(context), k])
            w = w + self._noise_std * rng.standard_normal(WRENCH_SIZE)
        output.SetFromVector(w)


def AddWristForceTorqueSensor(builder, plant, weld_joint, sensor_frame=None, name=None, **kw):
    """Adds a :class:`WristForceTorqueSensor` wired to ``plant``'s reaction forces."""
    sensor = builder.AddSystem(WristForceTorqueSensor(plant, weld_joint, sensor_frame, **kw))
    sensor.set_name(name or f"{weld_joint.name()}_ft_sensor")
    builder.Connect(plant.get_reaction_forces_output_port(), sensor.reaction_forces_input_port())
    return sensor
