"""ContactDetector: touches sensed by the wrist force/torque sensor (thesis eq 4.8, stage S2)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import Context, EventStatus, LeafSystem, State

from vhdrake.core.contact import Contact


@dataclass(frozen=True)
class _DetectorState:
    """Latched reference force, arming, contact flag and the contacts found so far."""

    F0: np.ndarray  # reference force in the sensor frame, N (latched when armed)
    armed: bool
    in_contact: bool
    contacts: tuple[Contact, ...]

    def __deepcopy__(self, memo):
        return self  # immutable


def hand_contact_point(
    results: ContactResults, hand_bodies: set[int], hand_geometries: set
) -> np.ndarray | None:
    """Mean position (W, m) of the contacts between the hand and anything else, or None.

    Point-pair contacts (matched by body index) count with their contact points,
    hydroelastic ones (matched by geometry id) with the centroid of their contact surface.
    """
    points = []
    for i in range(results.num_point_pair_contacts()):
        info = results.point_pair_contact_info(i)
        pair = {int(info.bodyA_index()), int(info.bodyB_index())}
        if len(pair & hand_bodies) == 1:  # hand against something else
            points.append(np.asarray(info.contact_point()))
    for i in range(results.num_hydroelastic_contacts()):
        surface = results.hydroelastic_contact_info(i).contact_surface()
        if (surface.id_M() in hand_geometries) != (surface.id_N() in hand_geometries):
            points.append(np.asarray(surface.centroid()))
    return np.mean(points, axis=0) if points else None


class ContactDetector(LeafSystem):
    """Detects touches from the wrist wrench: ‖F − F0‖ > ΔF (eq 4.8).

    F0 is latched when ``armed`` rises (just before the expected contact); while armed, the
    first sample with ‖F − F0‖ > ``force_threshold`` records one contact, and the detector
    stays in contact until it is disarmed.

    The hand is given by its body indices (point contacts) and collision geometry ids
    (hydroelastic contacts); :meth:`for_bodies` collects both from a plant.

    Input ports:
        wrench: 6-vector [f; τ] in the sensor frame, N and N·m (WristForceTorqueSensor).
        armed: 1-vector, > 0.5 while a touch is expected.
        approach_direction_W: 3-vector, direction of the hand's motion in W; the contact's
            outward normal is taken as its opposite unless ``normal_W`` is connected.
        normal_W: 3-vector, W (optional): the outward normal to record instead, e.g. the
            surface estimate's normal at the planned target (right for oblique touches of a
            face, where −direction is off by the approach angle).
        contact_results: ``ContactResults`` of the plant (optional): the contact position is
            the mean of the hand's contact points.
        touch_point_W: 3-vector, W, m (optional): the position used when no contact results
            are connected or none involve the hand (e.g. the fingertip from kinematics).
    Output ports:
        contacts: ``list[Contact]`` found so far (source ``"wrist_ft"``), in time order.
        in_contact: 1-vector, 1 while a detected contact holds.
    State:
        one abstract value (latched F0, armed flag, contact flag, contacts).
    """

    def __init__(
        self,
        hand_body_indices=(),
        hand_geometry_ids=(),
        force_threshold: float = 2.0,
        period: float = 0.002,
    ):
        super().__init__()
        if not (np.isfinite(force_threshold) and force_threshold > 0):
            raise ValueError(
                f"force_threshold: expected a positive force in N, got {force_threshold}"
            )
        if not (np.isfinite(period) and period > 0):
            raise ValueError(f"period: expected a positive period in s, got {period}")
        self._hand = {int(b) for b in hand_body_indices}
        self._hand_geometries = set(hand_geometry_ids)
        self._threshold = float(force_threshold)
        self._wrench = self.DeclareVectorInputPort("wrench", 6)
        self._armed = self.DeclareVectorInputPort("armed", 1)
        self._direction = self.DeclareVectorInputPort("approach_direction_W", 3)
        self._normal = self.DeclareVectorInputPort("normal_W", 3)
        self._results = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults())
        )
        self._touch_point = self.DeclareVectorInputPort("touch_point_W", 3)
        initial = _DetectorState(np.zeros(3), False, False, ())
        self._state = self.DeclareAbstractState(AbstractValue.Make(initial))
        ticket = {self.abstract_state_ticket(self._state)}
        self._contacts_port = self.DeclareAbstractOutputPort(
            "contacts",
            lambda: AbstractValue.Make([]),
            self._calc_contacts,
            prerequisites_of_calc=ticket,
        )
        self._flag_port = self.DeclareVectorOutputPort(
            "in_contact", 1, self._calc_flag, prerequisites_of_calc=ticket
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)

    @classmethod
    def for_bodies(cls, plant, body_indices, **kwargs) -> ContactDetector:
        """A detector for the given hand bodies of ``plant`` (and their collision geometries)."""
        bodies = [plant.get_body(b) for b in body_indices]
        geometries = [g for b in bodies for g in plant.GetCollisionGeometriesForBody(b)]
        return cls([b.index() for b in bodies], geometries, **kwargs)

    def wrench_input_port(self):
        return self._wrench

    def armed_input_port(self):
        return self._armed

    def approach_direction_input_port(self):
        return self._direction

    def normal_input_port(self):
        return self._normal

    def contact_results_input_port(self):
        return self._results

    def touch_point_input_port(self):
        return self._touch_point

    def contacts_output_port(self):
        return self._contacts_port

    def in_contact_output_port(self):
        return self._flag_port

    def _position(self, context: Context) -> np.ndarray | None:
        if self._results.HasValue(context):
            p = hand_contact_point(self._results.Eval(context), self._hand, self._hand_geometries)
            if p is not None:
                return p
        if self._touch_point.HasValue(context):
            return np.asarray(self._touch_point.Eval(context), dtype=np.float64)
        return None

    def _update(self, context: Context, state: State) -> EventStatus:
        s: _DetectorState = context.get_abstract_state(self._state).get_value()
        armed = bool(self._armed.Eval(context)[0] > 0.5)
        force = np.asarray(self._wrench.Eval(context)[:3], dtype=np.float64)
        if not np.all(np.isfinite(force)):
            raise ValueError(f"wrench: expected finite forces, got {force}")
        new = s
        if armed and not s.armed:  # rising edge: latch the reference force
            new = _DetectorState(force, True, False, s.contacts)
        elif not armed and s.armed:
            new = _DetectorState(s.F0, False, False, s.contacts)
        elif armed and not s.in_contact and np.linalg.norm(force - s.F0) > self._threshold:
            p = self._position(context)
            if self._normal.HasValue(context):
                n = np.asarray(self._normal.Eval(context), dtype=np.float64)
            else:
                n = -np.asarray(self._direction.Eval(context), dtype=np.float64)
            if p is not None and np.linalg.norm(n) > 1e-9:
                contact = Contact(p_W=p, n_W=n, time=context.get_time(), source="wrist_ft")
                new = _DetectorState(s.F0, True, True, s.contacts + (contact,))
        if new is s:
            return EventStatus.DidNothing()
        state.get_mutable_abstract_state(self._state).set_value(new)
        return EventStatus.Succeeded()

    def _calc_contacts(self, context: Context, output: AbstractValue) -> None:
        output.set_value(list(context.get_abstract_state(self._state).get_value().contacts))

    def _calc_flag(self, context: Context, output) -> None:
        s = context.get_abstract_state(self._state).get_value()
        output.SetFromVector([1.0 if s.in_contact else 0.0])
