"""ObjectCloudExtractor: head-camera depth cloud → object points with outward normals (S1)."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.perception import PointCloud
from pydrake.systems.framework import Context, EventStatus, LeafSystem, State

from vhdrake.perception.object_cloud import (
    ObjectCloud,
    PerceptionParams,
    extract_object_cloud,
    make_point_cloud,
)


class ObjectCloudExtractor(LeafSystem):
    """Segments the object from a world-frame depth point cloud (thesis §4.2.3).

    Input ports:
        point_cloud: ``PointCloud`` in W (m), e.g. from ``DepthImageToPointCloud``; points
            without depth are NaN/inf and are ignored.
        X_WC: ``RigidTransform``, the camera pose in W (normals are oriented towards it).
    Output ports:
        object_cloud: ``PointCloud`` in W with outward unit normals, about
            ``params.target_points`` points (empty when there is no object).
        status: ``str`` — ``"ok"``, ``"empty_depth"`` (no valid depth), ``"no_object"``
            (nothing left after table removal and segmentation) or ``"waiting"`` (not yet run).
    State:
        one abstract value, the last :class:`~vhdrake.perception.object_cloud.ObjectCloud`.

    The pipeline (:func:`vhdrake.perception.object_cloud.extract_object_cloud`) runs in a periodic
    unrestricted update every ``period`` s (and at initialisation); outputs only read state, so
    a bad frame degrades to an empty cloud and a status instead of an exception. Wiring it to
    the station's camera: :func:`vhdrake.station.wiring.AddObjectCloudExtractor`.
    """

    def __init__(self, params: PerceptionParams | None = None, period: float = 0.1):
        super().__init__()
        if not (np.isfinite(period) and period > 0):
            raise ValueError(f"period: expected a positive period in s, got {period}")
        self._params = params or PerceptionParams()
        self._cloud_port = self.DeclareAbstractInputPort(
            "point_cloud", AbstractValue.Make(PointCloud())
        )
        self._pose_port = self.DeclareAbstractInputPort(
            "X_WC", AbstractValue.Make(RigidTransform())
        )
        self._state = self.DeclareAbstractState(AbstractValue.Make(ObjectCloud.empty("waiting")))
        ticket = {self.abstract_state_ticket(self._state)}
        self._object_port = self.DeclareAbstractOutputPort(
            "object_cloud",
            lambda: AbstractValue.Make(make_point_cloud(np.empty((0, 3)), np.empty((0, 3)))),
            self._calc_cloud,
            prerequisites_of_calc=ticket,
        )
        self._status_port = self.DeclareAbstractOutputPort(
            "status",
            lambda: AbstractValue.Make("waiting"),
            self._calc_status,
            prerequisites_of_calc=ticket,
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._update)

    def point_cloud_input_port(self):
        return self._cloud_port

    def camera_pose_input_port(self):
        return self._pose_port

    def object_cloud_output_port(self):
        return self._object_port

    def status_output_port(self):
        return self._status_port

    def last_result(self, context: Context) -> ObjectCloud:
        """The last pipeline result stored in this system's ``context``."""
        return context.get_abstract_state(self._state).get_value()

    def _update(self, context: Context, state: State) -> EventStatus:
        if not self._cloud_port.HasValue(context) or not self._pose_port.HasValue(context):
            return EventStatus.DidNothing()
        cloud = self._cloud_port.Eval(context)
        X_WC = self._pose_port.Eval(context)
        points = np.asarray(cloud.xyzs(), dtype=np.float64).T if cloud.size() else np.empty((0, 3))
        result = extract_object_cloud(points, X_WC.translation(), self._params)
        state.get_mutable_abstract_state(self._state).set_value(result)
        return EventStatus.Succeeded()

    def _calc_cloud(self, context: Context, output: AbstractValue) -> None:
        result: ObjectCloud = context.get_abstract_state(self._state).get_value()
        output.set_value(make_point_cloud(result.points, result.normals))

    def _calc_status(self, context: Context, output: AbstractValue) -> None:
        output.set_value(context.get_abstract_state(self._state).get_value().status)
