"""Station wiring helpers: S1 (the object cloud, thesis §4.2.3) on the head camera.

:func:`AddObjectCloudExtractor` wires a station's depth image through the robot self-filter,
``DepthImageToPointCloud`` and the :class:`ObjectCloudExtractor`; :func:`LookAtObject` builds
a station, lets it look for a moment and returns what S1 saw. Positions in W, m; times in s.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.math import RigidTransform
from pydrake.perception import BaseField, DepthImageToPointCloud
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import PixelType

from vhdrake.perception.free_space import DepthView
from vhdrake.perception.object_cloud import ObjectCloud, PerceptionParams
from vhdrake.station.build import MakeVhStation, VhStation, fix_station_inputs
from vhdrake.station.scenario import Scenario, camera_info
from vhdrake.systems.sensors.object_cloud_extractor import ObjectCloudExtractor
from vhdrake.systems.sensors.robot_self_filter import RobotSelfFilter, model_render_labels


def workspace_crop(scenario: Scenario) -> tuple[list[float], list[float]]:
    """The box above the scenario's table top where objects are looked for (W, m)."""
    t = scenario.table
    sx, sy, _ = t.size
    lower = [t.center_xy[0] - sx / 2, t.center_xy[1] - sy / 2, t.top_height - 0.03]
    upper = [t.center_xy[0] + sx / 2, t.center_xy[1] + sy / 2, t.top_height + 0.40]
    return lower, upper


def AddObjectCloudExtractor(
    builder: DiagramBuilder,
    station: VhStation,
    params: PerceptionParams | None = None,
    period: float | None = None,
    name: str = "object_cloud_extractor",
) -> ObjectCloudExtractor:
    """Wires station depth → :class:`RobotSelfFilter` → ``DepthImageToPointCloud`` →
    :class:`ObjectCloudExtractor` in ``builder`` (which holds ``station``).

    Without an explicit crop the workspace box comes from the station's table. The period
    (s) defaults to the camera's frame period. With ``params.self_filter`` (default) the depth
    pixels that the head camera's label image assigns to the robot are dropped (the label
    renders only when the extractor updates).
    """
    scenario = station.info.scenario
    if not scenario.camera.enabled:
        raise ValueError("scenario.camera.enabled: the object cloud needs the head camera")
    params = params or PerceptionParams()
    if params.crop_lower is None or params.crop_upper is None:
        params.crop_lower, params.crop_upper = workspace_crop(scenario)
    depth_port = station.GetOutputPort("head_camera.depth_image")
    if params.self_filter:
        labels = model_render_labels(
            station.plant(), station.scene_graph(), station.info.robot_instance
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


def LookAtObject(
    scenario: Scenario, params: PerceptionParams | None = None, duration: float = 0.06
) -> tuple[ObjectCloud, str, RigidTransform]:
    """Simulates the station for ``duration`` s and returns what S1 saw and where the object is.

    Returns ``(object_cloud, status, X_WO)``: the extractor's ``ObjectCloud`` (W, m; its
    ``view`` holds the depth image with intrinsics and camera pose), its
    status string and the true object pose (a RigidTransform, for evaluation only). The arm
    holds its pose; the robot's own pixels are filtered out unless ``params.self_filter`` is
    False.
    """
    builder = DiagramBuilder()
    station = builder.AddSystem(MakeVhStation(scenario))
    station.set_name("station")
    extractor = AddObjectCloudExtractor(builder, station, params, period=duration / 2)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    fix_station_inputs(station, station.GetMyContextFromRoot(context))
    simulator = Simulator(diagram, context)
    ApplySimulatorConfig(station.info.scenario.simulator_config, simulator)
    simulator.AdvanceTo(duration)
    result = extractor.last_result(extractor.GetMyContextFromRoot(context))
    result = dataclasses.replace(result, view=_depth_view(diagram, station, context))
    plant = station.plant()
    X_WO = plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(context), station.info.object_body)
    return result, result.status, X_WO


def _depth_view(diagram, station: VhStation, context, name: str = "object_cloud_extractor"):
    """The depth image S1 used (robot pixels NaN when self-filtered), with the intrinsics
    and the camera pose X_WC of ``head_camera.X_WC`` (the sensor frame C itself: Drake's
    ``DepthImageToPointCloud`` takes the same port), as a :class:`DepthView`."""
    station_context = station.GetMyContextFromRoot(context)
    if diagram.HasSubsystemNamed(f"{name}_self_filter"):
        self_filter = diagram.GetSubsystemByName(f"{name}_self_filter")
        image = self_filter.depth_image_output_port().Eval(
            self_filter.GetMyContextFromRoot(context)
        )
    else:
        image = station.GetOutputPort("head_camera.depth_image").Eval(station_context)
    X_WC = station.GetOutputPort("head_camera.X_WC").Eval(station_context)
    cfg = station.info.scenario.camera
    return DepthView(
        depth=np.array(image.data, dtype=np.float64)[:, :, 0],
        K=camera_info(cfg).intrinsic_matrix(),
        X_WC=X_WC.GetAsMatrix4(),
        max_range=cfg.max_depth,
    )


__all__ = ["AddObjectCloudExtractor", "LookAtObject", "workspace_crop"]
