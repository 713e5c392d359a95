"""Stage S2 on the simulated ARMAR-6 station (thesis §4.2.2): look, then touch the unseen back.

:class:`StationExploration` builds the diagram once::

    station ─depth─► ObjectCloudExtractor ─cloud─► TouchSupervisor ─latched cloud─► GpisEstimator
    station ─camera pose, depth image─► TouchSupervisor
    station ─wrench, contact results─► ContactDetector ─contacts─► GpisEstimator, TouchSupervisor
    GpisEstimator ─estimate─► TouchSupervisor ─X_WG_desired─► station
    TouchSupervisor ─armed, direction, target normal─► ContactDetector
    station ─self-filtered depth, camera pose─► FreeSpaceEvidence ─free_space─► GpisEstimator
        (with ``priors``; FreeSpaceEvidence also reads the extractor's cloud)

and :meth:`StationExploration.run` simulates it from a fresh default context for a number of
touches (the diagram is reused, so rendering is set up once). Positions in W, m; times in s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from vhdrake.core.contact import Contact
from vhdrake.exploration.geometric_touch import SphereTouch, sweep_spheres
from vhdrake.exploration.visuo_haptic import TouchPlan
from vhdrake.perception.free_space import DepthView
from vhdrake.perception.object_cloud import PerceptionParams
from vhdrake.robot.hand_contact import hand_bodies
from vhdrake.station.build import MakeVhStation
from vhdrake.station.grasp_scene import prior_gpis
from vhdrake.station.scenario import Scenario, camera_info
from vhdrake.station.wiring import AddObjectCloudExtractor
from vhdrake.surface.estimate import GpisEstimate, GpisParams
from vhdrake.systems.estimators.gpis_estimator import AddGpisEstimator, GpisEstimator
from vhdrake.systems.sensors.contact_detector import ContactDetector
from vhdrake.systems.sensors.free_space_evidence import FreeSpaceEvidence
from vhdrake.systems.sensors.object_cloud_extractor import ObjectCloudExtractor
from vhdrake.systems.supervisors.touch_supervisor import (
    SupervisorStatus,
    TouchRecord,
    TouchSupervisor,
    TouchSupervisorParams,
)


@dataclass
class StationS2Result:
    """Outcome of :meth:`StationExploration.run`: the contacts (W), the plans in order, the
    approaches executed (:class:`~vhdrake.systems.supervisors.touch_supervisor.TouchRecord`),
    the misses, the targets rejected as unreachable, the final estimate, the visual cloud
    (points, normals (N, 3), W) the touches were planned from, the true object pose, why the
    run ended, the simulated time (s), the depth view latched with the cloud and, with
    ``priors``, the free-space evidence the estimate used (points (M, 3) W, distances (M,) m)."""

    contacts: list[Contact]
    plans: list[TouchPlan]
    touches: list[TouchRecord]
    misses: int
    unreachable: list[np.ndarray]
    estimate: GpisEstimate
    visual: tuple[np.ndarray, np.ndarray] | None
    X_WO: RigidTransform
    reason: str
    sim_time: float
    view: DepthView | None = None
    free_space: tuple[np.ndarray, np.ndarray] | None = None


@dataclass(frozen=True)
class TouchParts:
    """The S1/S2 systems :func:`AddTouchExploration` added, and the GPIS parameters used."""

    extractor: ObjectCloudExtractor
    estimator: GpisEstimator
    detector: ContactDetector
    supervisor: TouchSupervisor
    free_space: FreeSpaceEvidence | None
    gpis: GpisParams


def AddTouchExploration(
    builder: DiagramBuilder,
    station,
    params: TouchSupervisorParams | None = None,
    gpis: GpisParams | None = None,
    perception: PerceptionParams | None = None,
    force_threshold: float = 1.0,
    priors: bool = False,
) -> TouchParts:
    """Adds S1 and S2 for ``station`` (a :class:`~vhdrake.station.build.VhStation` in
    ``builder``, camera enabled) and wires them as in the module docstring, except the
    supervisor's ``X_WG_desired`` and the hand commands, which the caller connects (see
    :class:`StationExploration` for the parameters)."""
    scenario = station.info.scenario
    if not scenario.camera.enabled:
        raise ValueError("scenario.camera.enabled: S2 plans from the head camera's cloud")
    top = scenario.table.top_height
    gpis = gpis or GpisParams(support_z=top)
    if priors:
        gpis = prior_gpis(gpis, table_z=top)
    plant = station.plant()
    # S1 runs once: run() primes the depth hold with a rendered frame, so the extractor's
    # initialisation event already sees the object; its periodic event is never needed.
    extractor = AddObjectCloudExtractor(builder, station, perception, period=1e6)
    estimator = AddGpisEstimator(builder, gpis, update_period=0.05)
    hand = hand_bodies(plant, station.info.robot_instance)
    detector = builder.AddSystem(
        ContactDetector.for_bodies(plant, hand, force_threshold=force_threshold)
    )
    detector.set_name("contact_detector")
    supervisor = builder.AddSystem(
        TouchSupervisor(
            plant,
            station.scene_graph(),
            scenario.robot,
            params,
            support_z=gpis.support_z,
            camera_K=camera_info(scenario.camera).intrinsic_matrix(),
        )
    )
    supervisor.set_name("touch_supervisor")
    c = builder.Connect
    free_space = None
    if priors:
        free_space = _add_free_space(builder, station, extractor, estimator, top)
    c(extractor.object_cloud_output_port(), supervisor.visual_cloud_input_port())
    c(station.GetOutputPort("head_camera.X_WC"), supervisor.camera_pose_input_port())
    c(station.GetOutputPort("head_camera.depth_image"), supervisor.depth_image_input_port())
    c(supervisor.latched_cloud_output_port(), estimator.visual_cloud_input_port())
    c(detector.contacts_output_port(), estimator.contacts_input_port())
    c(detector.contacts_output_port(), supervisor.contacts_input_port())
    c(estimator.estimate_output_port(), supervisor.estimate_input_port())
    c(station.GetOutputPort("plant.body_poses"), supervisor.body_poses_input_port())
    c(station.GetOutputPort("plant.state"), supervisor.plant_state_input_port())
    c(supervisor.armed_output_port(), detector.armed_input_port())
    c(supervisor.approach_direction_output_port(), detector.approach_direction_input_port())
    c(supervisor.target_normal_output_port(), detector.normal_input_port())
    c(station.GetOutputPort("wrist_ft.wrench"), detector.wrench_input_port())
    c(station.GetOutputPort("plant.contact_results"), detector.contact_results_input_port())
    return TouchParts(extractor, estimator, detector, supervisor, free_space, gpis)


def prime_depth_hold(station, context) -> None:
    """Renders the head camera once into its depth hold in the root ``context``, so S1's
    initialisation already sees the object (the hold's periodic update comes later)."""
    camera, hold = station.info.head_camera, station.info.head_camera_depth_hold
    image = camera.depth_image_32F_output_port().Eval(camera.GetMyContextFromRoot(context))
    hold.GetMyMutableContextFromRoot(context).get_mutable_abstract_state(0).set_value(image)


def _add_free_space(builder, station, extractor, estimator, top: float) -> FreeSpaceEvidence:
    """FreeSpaceEvidence on the depth image S1 uses (robot pixels NaN when S1
    self-filters), the camera pose and S1's cloud, feeding ``estimator``."""
    cfg = station.info.scenario.camera
    free = builder.AddSystem(
        FreeSpaceEvidence(camera_info(cfg).intrinsic_matrix(), max_range=cfg.max_depth, floor_z=top)
    )
    free.set_name("free_space_evidence")
    name = f"{extractor.get_name()}_self_filter"
    if builder.HasSubsystemNamed(name):
        depth = builder.GetSubsystemByName(name).depth_image_output_port()
    else:
        depth = station.GetOutputPort("head_camera.depth_image")
    builder.Connect(depth, free.depth_image_input_port())
    builder.Connect(station.GetOutputPort("head_camera.X_WC"), free.camera_pose_input_port())
    builder.Connect(extractor.object_cloud_output_port(), free.object_cloud_input_port())
    builder.Connect(free.free_space_output_port(), estimator.free_space_input_port())
    return free


class StationExploration:
    """The S2 diagram for ``scenario`` (camera enabled): built once, run many times.

    ``force_threshold`` is the detector's ΔF (N): 1 N, as the touch on a box at 3 cm/s was
    measured within 0.9 mm of the geometric touch at 1 N and 7.7 mm at 3 N (the fingertip
    slides on while the force builds up); ``gpis.support_z`` defaults to the table top;
    ``meshcat`` shows the station. ``priors`` (not in the thesis): the GPIS uses the scene
    priors of ``apps/bench_fusion.py --priors`` — :func:`~vhdrake.station.grasp_scene.prior_gpis`
    of ``gpis`` at the table top, and the head camera's free space near the object
    (:class:`~vhdrake.systems.sensors.free_space_evidence.FreeSpaceEvidence` on S1's
    self-filtered depth image) as outside evidence (``self.free_space``; None without).
    """

    def __init__(
        self,
        scenario: Scenario,
        params: TouchSupervisorParams | None = None,
        gpis: GpisParams | None = None,
        perception: PerceptionParams | None = None,
        force_threshold: float = 1.0,
        meshcat: Meshcat | None = None,
        priors: bool = False,
    ):
        builder = DiagramBuilder()
        station = builder.AddSystem(MakeVhStation(scenario, meshcat))
        station.set_name("station")
        parts = AddTouchExploration(
            builder, station, params, gpis, perception, force_threshold, priors
        )
        c = builder.Connect
        c(parts.supervisor.X_WG_desired_output_port(), station.GetInputPort("arm.X_WG_desired"))
        for name, value in (("finger", 0.0), ("thumb", 0.0)):  # open hand
            src = builder.AddSystem(ConstantVectorSource([value]))
            src.set_name(f"{name}_command")
            c(src.get_output_port(), station.GetInputPort(f"hand.{name}_command"))
        self.diagram = builder.Build()
        self.diagram.set_name("station_s2")
        self.station, self.supervisor, self.estimator = station, parts.supervisor, parts.estimator
        self.detector, self.extractor, self.scenario = parts.detector, parts.extractor, scenario
        self.gpis, self.free_space = parts.gpis, parts.free_space
        self.simulator = Simulator(self.diagram)
        ApplySimulatorConfig(scenario.simulator_config, self.simulator)

    def geometric_touches(self, result: StationS2Result) -> list[SphereTouch | None]:
        """The geometric version of each of ``result``'s touches: the open hand's fingertips
        as measured when armed, swept from the plan's start along its direction against the
        ground-truth mesh at ``result.X_WO``
        (:func:`~vhdrake.exploration.geometric_touch.sweep_spheres`)."""
        radii = [t.radius for t in self.supervisor.fingertips]
        return [
            sweep_spheres(
                self.station.info.object_model,
                result.X_WO,
                r.plan.start,
                r.plan.direction,
                self.supervisor.params.plan.max_travel,
                radii,
                r.tip_offsets_W,
            )
            for r in result.touches
        ]

    def run(
        self,
        num_touches: int,
        max_time: float = 60.0,
        realtime_rate: float = 0.0,
        monitor=None,
        noise_seed: int | None = None,
    ) -> StationS2Result:
        """Looks, then touches until ``num_touches`` contacts, no reachable target, the
        attempts or ``max_time`` (s, simulated) run out. ``monitor(diagram_context)`` is
        called every 0.1 s of simulated time (e.g. to draw). ``noise_seed`` seeds the
        station's sensor noise for this run (default: ``scenario.random_seed``)."""
        if not (np.isfinite(max_time) and max_time > 0):
            raise ValueError(f"max_time: expected a positive time in s, got {max_time!r}")
        sup = self.supervisor
        context = self.diagram.CreateDefaultContext()
        sup.set_num_touches(sup.GetMyMutableContextFromRoot(context), num_touches)
        if noise_seed is not None:
            station_context = self.station.GetMyMutableContextFromRoot(context)
            self.station.set_noise_seed(station_context, noise_seed)
        prime_depth_hold(self.station, context)
        self.simulator.reset_context(context)
        self.simulator.set_target_realtime_rate(realtime_rate)
        self.simulator.Initialize()
        sup_ctx = sup.GetMyContextFromRoot(context)
        t = 0.0
        while t < max_time:
            t = min(t + 0.1, max_time)
            self.simulator.AdvanceTo(t)
            if monitor is not None:
                monitor(context)
            if sup.status_output_port().Eval(sup_ctx).mode == "done":
                break
        status: SupervisorStatus = sup.status_output_port().Eval(sup_ctx)
        contacts = list(
            self.detector.contacts_output_port().Eval(self.detector.GetMyContextFromRoot(context))
        )
        plant = self.station.plant()
        X_WO = plant.EvalBodyPoseInWorld(
            plant.GetMyContextFromRoot(context), self.station.info.object_body
        )
        estimate = self.estimator.current_estimate(self.estimator.GetMyContextFromRoot(context))
        free = None
        if self.free_space is not None:
            free = self.free_space.free_space_output_port().Eval(
                self.free_space.GetMyContextFromRoot(context)
            )
        return StationS2Result(
            contacts=contacts,
            plans=list(status.plans),
            touches=list(status.touches),
            misses=status.misses,
            unreachable=list(status.unreachable),
            estimate=estimate,
            visual=status.visual,
            X_WO=X_WO,
            reason=status.reason or f"time out at {t:.1f} s",
            sim_time=t,
            view=status.view,
            free_space=free,
        )
