"""GpisEstimator: the surface estimate (GPIS with normals) as a Drake LeafSystem."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.perception import PointCloud
from pydrake.systems.framework import (
    Context,
    DiagramBuilder,
    EventStatus,
    LeafSystem,
    State,
)

from vhdrake.core.contact import Contact, contacts_to_arrays
from vhdrake.surface.estimate import GpisEstimate, GpisParams, estimate_surface


@dataclass(frozen=True)
class _FitRecord:
    """What the current estimate was fitted to (state; immutable, shared across clones)."""

    estimate: GpisEstimate
    cloud_key: bytes
    contacts: tuple[Contact, ...]

    def __deepcopy__(self, memo):
        return self


def _cloud_key(cloud: PointCloud, use_normals: bool) -> tuple[bytes, np.ndarray, np.ndarray]:
    """Fingerprint of a cloud plus its finite points (N, 3) and normals (N, 3)."""
    if cloud.size() == 0:
        return b"", np.empty((0, 3)), np.empty((0, 3))
    if use_normals and not cloud.has_normals():
        raise ValueError(
            "visual_cloud: GPIS with normals needs a PointCloud with normals "
            "(Fields(BaseField.kXYZs | BaseField.kNormals))"
        )
    xyz = np.asarray(cloud.xyzs(), dtype=np.float64).T
    nrm = np.asarray(cloud.normals(), dtype=np.float64).T if cloud.has_normals() else None
    digest = hashlib.blake2b(xyz.tobytes(), digest_size=16)
    keep = np.all(np.isfinite(xyz), axis=1)
    if nrm is not None:
        digest.update(nrm.tobytes())
        keep &= np.all(np.isfinite(nrm), axis=1) & (np.linalg.norm(nrm, axis=1) > 1e-9)
    normals = nrm[keep] if nrm is not None else np.empty((0, 3))
    return digest.digest(), xyz[keep], normals


class GpisEstimator(LeafSystem):
    """Fuses a visual point cloud and tactile contacts into one GPIS surface estimate.

    Input ports:
        visual_cloud: ``PointCloud`` in W with outward normals (may be empty; points or
            normals that are NaN are dropped). Optional: unconnected means no visual data.
        contacts: ``list[Contact]`` in W, in the order they were made. Optional.
        free_space: ``(points (M, 3), distances (M,))`` in W, m: outside evidence (points at
            least that far outside the object, e.g. the camera's free space,
            :func:`~vhdrake.perception.free_space.object_free_evidence`). Optional.
    Output ports:
        estimate: ``GpisEstimate`` (mean/gradient/variance queries in W, m; mesh in W).
    State:
        one abstract value: the estimate and a record of the inputs it was fitted to.

    A periodic unrestricted update (``update_period`` s, and once at initialisation) compares
    the inputs with what was fitted: a changed cloud, or contacts that are not an extension
    of the fitted list, refit from scratch; contacts appended at the end are added
    incrementally (block Cholesky/LDLᵀ); unchanged inputs cost nothing.
    """

    def __init__(self, params: GpisParams | None = None, update_period: float = 0.05):
        super().__init__()
        if not (np.isfinite(update_period) and update_period > 0):
            raise ValueError(f"update_period: expected a positive period in s, got {update_period}")
        self._params = params or GpisParams()
        self._cloud_port = self.DeclareAbstractInputPort(
            "visual_cloud", AbstractValue.Make(PointCloud())
        )
        self._contacts_port = self.DeclareAbstractInputPort("contacts", AbstractValue.Make([]))
        self._free_port = self.DeclareAbstractInputPort(
            "free_space", AbstractValue.Make((np.empty((0, 3)), np.empty(0)))
        )
        empty = _FitRecord(GpisEstimate(params=self._params), b"", ())
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(empty))
        self._estimate_port = self.DeclareAbstractOutputPort(
            "estimate",
            lambda: AbstractValue.Make(GpisEstimate(params=self._params)),
            self._calc_estimate,
            prerequisites_of_calc={self.abstract_state_ticket(self._state_index)},
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(update_period, 0.0, self._update)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._update)

    def visual_cloud_input_port(self):
        return self._cloud_port

    def contacts_input_port(self):
        return self._contacts_port

    def free_space_input_port(self):
        return self._free_port

    def estimate_output_port(self):
        return self._estimate_port

    @property
    def params(self) -> GpisParams:
        return self._params

    def _read_contacts(self, context: Context) -> tuple[Contact, ...]:
        if not self._contacts_port.HasValue(context):
            return ()
        contacts = tuple(self._contacts_port.Eval(context))
        contacts_to_arrays(contacts)  # validates the element types, naming the bad index
        return contacts

    def _read_free(self, context: Context) -> tuple[np.ndarray, np.ndarray] | None:
        if not self._free_port.HasValue(context):
            return None
        value = self._free_port.Eval(context)
        try:
            points, distances = value
            points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
            distances = np.asarray(distances, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError) as err:
            raise ValueError(
                f"free_space: expected (points (M, 3), distances (M,)), got {value!r}"
            ) from err
        return (points, distances) if len(points) else None

    def _refit(self, context: Context) -> _FitRecord | None:
        """The fit record for the current inputs, or None when the state already matches."""
        record: _FitRecord = context.get_abstract_state(self._state_index).get_value()
        cloud = self._cloud_port.Eval(context) if self._cloud_port.HasValue(context) else None
        key, vp, vn = _cloud_key(cloud or PointCloud(), self._params.use_normals)
        free = self._read_free(context)
        if free is not None:
            key += hashlib.blake2b(free[0].tobytes() + free[1].tobytes(), digest_size=16).digest()
        contacts = self._read_contacts(context)
        fitted = record.contacts
        if (
            key == record.cloud_key
            and len(contacts) == len(fitted)
            and all(a.same_as(b) for a, b in zip(contacts, fitted, strict=True))
        ):
            return None
        is_extension = (
            key == record.cloud_key
            and len(contacts) > len(fitted)
            and all(a.same_as(b) for a, b in zip(contacts, fitted, strict=False))
        )
        if is_extension:
            cp, cn = contacts_to_arrays(contacts[len(fitted) :])
            estimate = record.estimate.with_contacts(cp, cn)
        else:
            cp, cn = contacts_to_arrays(contacts)
            kw = {} if free is None else dict(free_points=free[0], free_distances=free[1])
            estimate = estimate_surface(vp, vn, cp, cn, self._params, **kw)
        return _FitRecord(estimate, key, contacts)

    def _update(self, context: Context, state: State) -> EventStatus:
        record = self._refit(context)
        if record is None:
            return EventStatus.DidNothing()
        state.get_mutable_abstract_state(self._state_index).set_value(record)
        return EventStatus.Succeeded()

    def current_estimate(self, context: Context) -> GpisEstimate:
        """The estimate of the inputs as they are now, without waiting for the next periodic
        update (the output port lags the inputs by up to ``update_period``); the state is not
        changed. For reading the final estimate after a simulation stops."""
        record = self._refit(context)
        if record is None:
            record = context.get_abstract_state(self._state_index).get_value()
        return record.estimate

    def _calc_estimate(self, context: Context, output: AbstractValue) -> None:
        record = context.get_abstract_state(self._state_index).get_value()
        output.set_value(record.estimate)


def AddGpisEstimator(
    builder: DiagramBuilder,
    params: GpisParams | None = None,
    update_period: float = 0.05,
    name: str = "gpis_estimator",
) -> GpisEstimator:
    """Add a named :class:`GpisEstimator` to ``builder`` and return it."""
    system = builder.AddSystem(GpisEstimator(params, update_period))
    system.set_name(name)
    return system
