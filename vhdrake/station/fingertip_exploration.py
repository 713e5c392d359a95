"""The free-fingertip exploration diagram (thesis §3.6.1): one fingertip and one object in Drake.

Diagram (all W, metres)::

    FingertipKinematics ──q──► MultibodyPositionToGeometryPose ──► SceneGraph ──query──┐
          ▲   └──X_WF──────────────────────────────────────────┐                       ▼
          │                                                     ▼         FingertipTactileSensor
          └──V_WF── ExplorationPlanner ◄──estimate── GpisEstimator ◄──contacts──┘
                           ▲ initial_target (object CoM, fixed)

The fingertip is a free body (a sphere of ``fingertip_radius``, standing in for the 18 × 18 ×
8 mm sensor) in a MultibodyPlant that also holds the object, welded at ``X_WO``. The plant
only describes geometry: :class:`FingertipKinematics` integrates the commanded spatial
velocity (velocity mode, as the thesis's simulator) and SceneGraph poses come from its
positions, so a step costs microseconds. Contact is a SceneGraph signed-distance query in the
sensor; the planner stops the fingertip on each touch.

:class:`FingertipExploration` builds the diagram once per object; its ``set_run`` prepares a
context for one run (start pose, strategy, seed), so the same diagram runs any seed. The
benchmark harness around it (termination and metrics from the ground truth) is
``vhdrake.experiments.exploration_sim``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Meshcat, SceneGraph, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.framework import Context, DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource
from pydrake.systems.rendering import MultibodyPositionToGeometryPose

from vhdrake import exploration as ex
from vhdrake import objects
from vhdrake.surface.estimate import GpisParams
from vhdrake.systems.estimators.gpis_estimator import AddGpisEstimator
from vhdrake.systems.planners.exploration_planner import ExplorationPlanner, PlannerParams
from vhdrake.systems.plants.fingertip_kinematics import FingertipKinematics
from vhdrake.systems.sensors.fingertip_tactile_sensor import (
    FingertipTactileSensor,
    TactileSensorParams,
)
from vhdrake.systems.visualizers.exploration_meshcat_visualizer import ExplorationMeshcatVisualizer
from vhdrake.systems.visualizers.gpis_meshcat_visualizer import GpisMeshcatVisualizer
from vhdrake.visualization import OBJECT_YELLOW, draw_mesh


@dataclass(kw_only=True)
class FingertipExplorationParams:
    """The scene and systems of one free-fingertip exploration (units in comments)."""

    object_name: str = "sphere"  # object library name (vhdrake.objects.load)
    collision: str = "coacd"  # mesh objects' collision geometry: "coacd" or "convex_hull"
    object_position: tuple[float, float, float] = (0.0, 0.0, 0.0)  # CoM in W, m
    workspace_half_extent: float = 1.0  # the object's CoM must lie in this cube around 0, m
    fingertip_radius: float = 0.005  # m (sphere standing in for the 18 × 18 × 8 mm sensor)
    time_step: float = 0.008  # s; at v0 = 8 cm/s the fingertip moves 0.64 mm per step
    start_margin: float = 0.08  # start this far outside the object's bounding sphere, m
    estimator_period: float = 0.05  # GPIS refit check period, s (the planner waits for it)
    # GPIS of the exploration: thin plate with R = max(30 cm, 2 × data extent), coarse mesh
    # for display. R near the data extent (eq 3.44) lets the estimate grow spurious sheets a
    # few cm from clustered early contacts and bulge over unexplored patches; and with R
    # just above the extent one eigenvalue of the indefinite joint covariance crosses zero
    # and the far field blows up (sheets at the grid box on the pitcher). With R ≥ 2 × extent
    # the gradient-gradient block 6(R − 2d) is positive for every pair
    # (docs/results/exploration.md).
    gpis: GpisParams = field(
        default_factory=lambda: GpisParams(mesh_resolution=24, radius_min=0.3, radius_factor=2.0)
    )
    planner: PlannerParams = field(default_factory=PlannerParams)
    sensor: TactileSensorParams = field(default_factory=TactileSensorParams)


class FingertipExploration:
    """The exploration diagram for one object, built once (see the module docstring).

    Attributes: ``params``, ``object`` (the ``ObjectModel``), ``X_WO`` (object pose in W),
    ``diagram`` and its systems ``kinematics``, ``sensor``, ``estimator``, ``planner``;
    ``plant`` describes the geometry only and is not part of the diagram.
    ``meshcat``: draw the object, the estimate and the exploration there (Table 3.4 colours).
    """

    def __init__(
        self, params: FingertipExplorationParams | None = None, meshcat: Meshcat | None = None
    ):
        self.params = p = params or FingertipExplorationParams()
        self.object = objects.load(p.object_name, collision=p.collision)
        p_WO = np.asarray(p.object_position, dtype=np.float64)
        if p_WO.shape != (3,) or not np.all(np.isfinite(p_WO)):
            raise ValueError(f"object_position: expected 3 finite numbers, got {p_WO}")
        if np.any(np.abs(p_WO) > p.workspace_half_extent):
            raise ValueError(
                f"object_position: {p_WO.tolist()} lies outside the workspace "
                f"(|x|, |y|, |z| ≤ {p.workspace_half_extent} m)"
            )
        self.X_WO = RigidTransform(p_WO)
        self.bounding_radius = float(np.max(np.linalg.norm(self.object.mesh.vertices, axis=1)))
        self._build(meshcat)

    def _build(self, meshcat: Meshcat | None) -> None:
        p = self.params
        builder = DiagramBuilder()
        scene_graph = builder.AddSystem(SceneGraph())
        scene_graph.set_name("scene_graph")
        plant = MultibodyPlant(0.0)
        plant.RegisterAsSourceForSceneGraph(scene_graph)
        objects.add_object_to_plant(plant, self.object, "object", self.X_WO, fixed=True)
        tip_model = plant.AddModelInstance("fingertip")
        tip = plant.AddRigidBody(
            "fingertip", tip_model, SpatialInertia.SolidSphereWithMass(0.01, p.fingertip_radius)
        )
        tip_geometry = plant.RegisterCollisionGeometry(
            tip, RigidTransform(), Sphere(p.fingertip_radius), "pad", CoulombFriction(0.5, 0.5)
        )
        plant.Finalize()
        self.plant = plant

        kin = builder.AddSystem(FingertipKinematics(p.time_step))
        kin.set_name("fingertip_kinematics")
        to_pose = builder.AddSystem(MultibodyPositionToGeometryPose(plant))
        to_pose.set_name("fingertip_to_geometry_pose")
        builder.Connect(kin.q_output_port(), to_pose.get_input_port())
        builder.Connect(
            to_pose.get_output_port(), scene_graph.get_source_pose_port(plant.get_source_id())
        )
        sensor = builder.AddSystem(FingertipTactileSensor(tip_geometry, p.sensor, p.time_step))
        sensor.set_name("fingertip_tactile_sensor")
        builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
        estimator = AddGpisEstimator(builder, p.gpis, update_period=p.estimator_period)
        builder.Connect(sensor.contacts_output_port(), estimator.contacts_input_port())
        planner = builder.AddSystem(ExplorationPlanner(p.planner, "igef", p.time_step))
        planner.set_name("exploration_planner")
        builder.Connect(kin.X_WF_output_port(), planner.X_WF_input_port())
        builder.Connect(sensor.contacts_output_port(), planner.contacts_input_port())
        builder.Connect(estimator.estimate_output_port(), planner.estimate_input_port())
        target = builder.AddSystem(ConstantVectorSource(self.X_WO.translation()))
        target.set_name("initial_target")
        builder.Connect(target.get_output_port(), planner.initial_target_input_port())
        builder.Connect(planner.V_WF_output_port(), kin.V_WF_input_port())
        if meshcat is not None:
            self._add_visualization(builder, meshcat, kin, sensor, estimator, planner)
        self.diagram = builder.Build()
        self.diagram.set_name("exploration")
        self.kinematics, self.sensor, self.estimator, self.planner = kin, sensor, estimator, planner

    def _add_visualization(self, builder, meshcat, kin, sensor, estimator, planner) -> None:
        """Table 3.4 drawing: object (yellow), GPIS (grey), fingertip, path and contacts
        (blue), candidate ratings (red → green)."""
        draw_mesh(meshcat, "/vhdrake/object", self.object.mesh, OBJECT_YELLOW, X_WM=self.X_WO)
        gpis_viz = builder.AddSystem(
            GpisMeshcatVisualizer(meshcat, "/vhdrake/gpis", period=0.1, color_by_variance=False)
        )
        gpis_viz.set_name("meshcat_gpis")
        builder.Connect(estimator.estimate_output_port(), gpis_viz.estimate_input_port())
        viz = builder.AddSystem(
            ExplorationMeshcatVisualizer(meshcat, fingertip_radius=self.params.fingertip_radius)
        )
        viz.set_name("meshcat_exploration")
        builder.Connect(kin.X_WF_output_port(), viz.X_WF_input_port())
        builder.Connect(sensor.contacts_output_port(), viz.contacts_input_port())
        builder.Connect(planner.status_output_port(), viz.status_input_port())

    def start_pose(self, seed: int) -> RigidTransform:
        """A seeded start: uniformly on a sphere around the CoM, ``start_margin`` outside the
        object's bounding sphere, fingertip z pointing away from the object."""
        rng = np.random.default_rng([int(seed), 99])
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        p_WF = self.X_WO.translation() + (self.bounding_radius + self.params.start_margin) * d
        return RigidTransform(RotationMatrix(ex.align_z(np.eye(3), d)), p_WF)

    def check_start(self, X_WF: RigidTransform) -> None:
        """Raise if the fingertip would start inside (or touching) the object."""
        p_O = self.X_WO.inverse().multiply(X_WF.translation())
        depth = float(objects.signed_distance(self.object, p_O[None])[0])  # > 0 inside
        if depth > -self.params.fingertip_radius:
            raise ValueError(
                f"start_position: the fingertip at {np.round(X_WF.translation(), 4).tolist()} "
                f"starts inside or touching the object (signed distance {-depth:.4f} m, "
                f"fingertip radius {self.params.fingertip_radius} m)"
            )

    def set_run(self, root_context: Context, X_WF: RigidTransform, seed: int, strategy: str):
        """Prepare ``root_context`` (the diagram's) for one run: the fingertip at ``X_WF``
        (checked with :meth:`check_start`), the planner's ``strategy`` and everyone's ``seed``."""
        ex.check_strategy(strategy)
        self.check_start(X_WF)
        self.kinematics.set_pose(self.kinematics.GetMyMutableContextFromRoot(root_context), X_WF)
        self.planner.set_run(self.planner.GetMyMutableContextFromRoot(root_context), seed, strategy)
        self.sensor.set_seed(self.sensor.GetMyMutableContextFromRoot(root_context), seed)
