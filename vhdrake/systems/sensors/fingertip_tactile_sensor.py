"""FingertipTactileSensor: the IMU + pressure fingertip sensor of thesis §3.4 as a LeafSystem."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import GeometryId, QueryObject
from pydrake.systems.framework import BasicVector, Context, EventStatus, LeafSystem, State

from vhdrake.core.contact import Contact
from vhdrake.perception.tactile_noise import THESIS_NORMAL_ERROR_DEG, perturb_normals
from vhdrake.systems import seed_parameter

TOUCH_SIZE = 8  # [pressed, pressure hPa, p_WC (3), n_W (3)]


@dataclass(frozen=True, kw_only=True)
class TactileSensorParams:
    """Parameters of the simulated sensor (units in comments)."""

    normal_noise_deg: float = THESIS_NORMAL_ERROR_DEG  # RMS tilt of the reported normal, deg
    pressure_gain: float = 20.0  # pressure rise per mm of indentation, hPa/mm (PU cover model)
    pressure_threshold: float = 1.0  # touch threshold, hPa (0.05 mm indentation by default)
    rearm_distance: float = 0.01  # m moved while pressed after which a new touch may register
    max_distance: float = 0.05  # distance queries are cut off beyond this, m

    def __post_init__(self):
        for name in ("normal_noise_deg", "pressure_threshold"):
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"TactileSensorParams.{name}: expected a number ≥ 0")
        for name in ("pressure_gain", "rearm_distance", "max_distance"):
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ValueError(f"TactileSensorParams.{name}: expected a positive number")


@dataclass(frozen=True)
class _SensorState:
    contacts: tuple[Contact, ...] = ()
    pressed: bool = False
    p_last: tuple[float, float, float] | None = None  # where the last touch registered, W

    def __deepcopy__(self, memo):
        return self


class FingertipTactileSensor(LeafSystem):
    """Touch events of a fingertip against the scene (thesis §3.4, §3.6.1).

    The fingertip is one SceneGraph geometry (``fingertip_geometry_id``); every other geometry
    it can collide with counts as the object. The signed distance φ (m) to the nearest of them
    gives the indentation ``max(0, −φ)`` and a pressure ``pressure_gain × indentation``; a
    touch is *pressed* above ``pressure_threshold``. The contact position is the fingertip
    surface point at the contact (fingertip kinematics: its pose times a point fixed in it);
    the normal is the true outward surface normal tilted by ``normal_noise_deg`` RMS (the
    IMU's error, §3.6.2), drawn from ``np.random.default_rng([seed, touch index])``.

    Input ports:
        query_object: ``QueryObject`` from the SceneGraph.
    Output ports:
        touch: vector [pressed (0/1), pressure hPa, p_WC (3) m, n_W (3)] now, noise-free normal
            (zeros when not within ``max_distance``); direct feed-through.
        contacts: ``list[Contact]`` (W, outward noisy normals, source "fingertip") of all
            registered touches, in order.
    Parameters: numeric parameter ``seed`` (one value) for the normal noise.
    State: one abstract value (registered contacts, pressed flag, position of the last touch).

    A periodic unrestricted update (``period`` s) registers a touch on each press, i.e. when
    pressed after having been released, or after moving ``rearm_distance`` while pressed.
    """

    def __init__(
        self,
        fingertip_geometry_id: GeometryId,
        params: TactileSensorParams | None = None,
        period: float = 0.005,
        default_seed: int = 0,
    ):
        super().__init__()
        if not (np.isfinite(period) and period > 0):
            raise ValueError(f"period: expected a positive period in s, got {period}")
        self._tip = fingertip_geometry_id
        self._params = params or TactileSensorParams()
        self._query_port = self.DeclareAbstractInputPort(
            "query_object", AbstractValue.Make(QueryObject())
        )
        self._seed_index = seed_parameter.declare_seed_parameter(self, default_seed)
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(_SensorState()))
        self._touch_port = self.DeclareVectorOutputPort(
            "touch",
            TOUCH_SIZE,
            self._calc_touch,
            prerequisites_of_calc={self.all_input_ports_ticket()},
        )
        self._contacts_port = self.DeclareAbstractOutputPort(
            "contacts",
            lambda: AbstractValue.Make([]),
            self._calc_contacts,
            prerequisites_of_calc={self.abstract_state_ticket(self._state_index)},
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)

    def query_object_input_port(self):
        return self._query_port

    def touch_output_port(self):
        return self._touch_port

    def contacts_output_port(self):
        return self._contacts_port

    @property
    def params(self) -> TactileSensorParams:
        return self._params

    def set_seed(self, context: Context, seed: int) -> None:
        """Sets the noise seed (a non-negative integer) in this system's ``context``."""
        seed_parameter.set_seed(context, self._seed_index, seed)

    def seed(self, context: Context) -> int:
        """The noise seed in this system's ``context``."""
        return seed_parameter.get_seed(context, self._seed_index)

    def _measure(self, context: Context) -> np.ndarray:
        """[pressed, pressure, p_WC, n_W (true)]."""
        out = np.zeros(TOUCH_SIZE)
        query: QueryObject = self._query_port.Eval(context)
        best = None
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(self._params.max_distance):
            if pair.id_A == self._tip:
                n_W = pair.nhat_BA_W  # from the object (B) towards the fingertip (A)
                p_FC, frame = pair.p_ACa, pair.id_A
            elif pair.id_B == self._tip:
                n_W = -pair.nhat_BA_W
                p_FC, frame = pair.p_BCb, pair.id_B
            else:
                continue
            if best is None or pair.distance < best[0]:
                best = (pair.distance, np.asarray(n_W), np.asarray(p_FC), frame)
        if best is None:
            return out
        phi, n_W, p_GC, gid = best
        X_WG = query.GetPoseInWorld(gid)
        pressure = self._params.pressure_gain * 1e3 * max(0.0, -phi)
        out[0] = float(pressure > self._params.pressure_threshold)
        out[1] = pressure
        out[2:5] = X_WG.multiply(p_GC)
        out[5:8] = n_W / max(np.linalg.norm(n_W), 1e-12)
        return out

    def _calc_touch(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._measure(context))

    def _update(self, context: Context, state: State) -> EventStatus:
        s: _SensorState = context.get_abstract_state(self._state_index).get_value()
        m = self._measure(context)
        pressed = bool(m[0])
        p = m[2:5]
        if not pressed:
            if s.pressed:
                state.get_mutable_abstract_state(self._state_index).set_value(
                    _SensorState(s.contacts, False, s.p_last)
                )
            return EventStatus.Succeeded()
        moved = s.p_last is None or np.linalg.norm(p - np.asarray(s.p_last)) > (
            self._params.rearm_distance
        )
        if s.pressed and not moved:
            return EventStatus.DidNothing()
        seed = self.seed(context)
        rng = np.random.default_rng([seed, len(s.contacts)])
        n = perturb_normals(m[5:8][None], self._params.normal_noise_deg, rng)[0]
        contact = Contact(p_W=p.copy(), n_W=n, time=context.get_time(), source="fingertip")
        state.get_mutable_abstract_state(self._state_index).set_value(
            _SensorState(s.contacts + (contact,), True, tuple(p))
        )
        return EventStatus.Succeeded()

    def _calc_contacts(self, context: Context, output: AbstractValue) -> None:
        output.set_value(list(context.get_abstract_state(self._state_index).get_value().contacts))
