"""ObjectCloudExtractor: head-camera depth cloud → object points with outward normals (S1)."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.perception import BaseField, DepthImageToPointCloud, PointCloud
from pydrake.systems.framework import (
    Context,
    Diagram,
    DiagramBuilder,
    EventStatus,
    LeafSystem,
    State,
)
from pydrake.systems.sensors import PixelType

from vhdrake.perception.object_cloud import (
    ObjectCloud,
    PerceptionParams,
    extract_object_cloud,
    make_point_cloud,
)
from vhdrake.systems.sensors.robot_self_filter import RobotSelfFilter, model_render_labels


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
    a bad frame degrades to an empty cloud and a status instead of an exception.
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


def workspace_crop(scenario) -> tuple[list[float], list[float]]:
    """The box above the scenario's table top where objects are looked for (W, m)."""
    t = scenario.table
    sx, sy, _ = t.size
    lower = [t.center_xy[0] - sx / 2, t.center_xy[1] - sy / 2, t.top_height - 0.03]
    upper = [t.center_xy[0] + sx / 2, t.center_xy[1] + sy / 2, t.top_height + 0.40]
    return lower, upper


def AddObjectCloudExtractor(
    builder: DiagramBuilder,
    station: Diagram,
    scenario,
    params: PerceptionParams | None = None,
    period: float | None = None,
    name: str = "object_cloud_extractor",
) -> ObjectCloudExtractor:
    """Wire station depth → :class:`RobotSelfFilter` → ``DepthImageToPointCloud`` →
    :class:`ObjectCloudExtractor`.

    ``station`` is the diagram of :func:`vhdrake.station.MakeVhStation` (added to ``builder``);
    without an explicit crop the workspace box comes from the scenario's table. The period
    defaults to the camera's frame period. With ``params.self_filter`` (default) the depth
    pixels that the head camera's label image assigns to ``station.robot_instance`` are dropped
    (the label renders only when the extractor updates).
    """
    from vhdrake.station import camera_info, station_plant

    if not scenario.camera.enabled:
        raise ValueError("scenario.camera.enabled: the object cloud needs the head camera")
    params = params or PerceptionParams()
    if params.crop_lower is None or params.crop_upper is None:
        params.crop_lower, params.crop_upper = workspace_crop(scenario)
    depth_port = station.GetOutputPort("head_camera.depth_image")
    if params.self_filter:
        robot = getattr(station, "robot_instance", None)
        if robot is None:
            raise ValueError("station: the robot self-filter needs MakeVhStation's robot_instance")
        labels = model_render_labels(
            station_plant(station), station.GetSubsystemByName("scene_graph"), robot
        )
        self_filter = builder.AddSystem(RobotSelfFilter(labels, params.self_filter_margin))
        self_filter.set_name(f"{name}_self_filter")
        builder.Connect(depth_port, self_filter.depth_image_input_port())
        builder.Connect(
            station.GetOutputPort("head_camera.label_image"), self_filter.label_image_input_port()
        )
        depth_port = self_filter.depth_image_output_port()
    to_cloud = builder.AddSystem(
        DepthImageToPointCloud(
            camera_info(scenario.camera), PixelType.kDepth32F, 1.0, BaseField.kXYZs
        )
    )
    to_cloud.set_name(f"{name}_depth_to_cloud")
    builder.Connect(depth_port, to_cloud.depth_image_input_port())
    builder.Connect(station.GetOutputPort("head_camera.X_WC"), to_cloud.camera_pose_input_port())
    extractor = builder.AddSystem(
        ObjectCloudExtractor(params, period or 1.0 / scenario.camera.rate_hz)
    )
    extractor.set_name(name)
    builder.Connect(to_cloud.point_cloud_output_port(), extractor.point_cloud_input_port())
    builder.Connect(station.GetOutputPort("head_camera.X_WC"), extractor.camera_pose_input_port())
    return extractor


def LookAtObject(scenario, params: PerceptionParams | None = None, duration: float = 0.06):
    """Simulate the station for ``duration`` s and return what S1 saw and where the object is.

    Returns ``(object_cloud, status, X_WO)``: the extractor's ``ObjectCloud`` (W, m), its
    status string and the true object pose (for evaluation only). The arm holds its pose; the
    robot's own pixels are filtered out unless ``params.self_filter`` is False.
    """
    from pydrake.systems.analysis import Simulator

    from vhdrake.station import MakeVhStation, fix_station_inputs, station_plant

    builder = DiagramBuilder()
    station = builder.AddSystem(MakeVhStation(scenario))
    station.set_name("station")
    extractor = AddObjectCloudExtractor(builder, station, scenario, params, period=duration / 2)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    fix_station_inputs(station, station.GetMyContextFromRoot(context))
    Simulator(diagram, context).AdvanceTo(duration)
    result = extractor.last_result(extractor.GetMyContextFromRoot(context))
    plant = station_plant(station)
    X_WO = plant.EvalBodyPoseInWorld(
        plant.GetMyContextFromRoot(context), plant.GetBodyByName("body")
    )
    return result, result.status, X_WO
