"""Simulated tactile exploration (thesis §3.6.1): a free fingertip and one object in Drake.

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

:class:`ExplorationSim` builds this once per object and runs explorations by resetting the
context: ``run(strategy, seed)`` → :class:`ExplorationResult` (Table 3.5 metrics). The harness —
never the planner — uses the ground truth for termination (≥ 80 % of the surface within r_E =
2 cm of a contact, or 10 touches without new explored surface) and for the metrics.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import SceneGraph, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import (
    BasicVector,
    Context,
    DiagramBuilder,
    EventStatus,
    LeafSystem,
)
from pydrake.systems.primitives import ConstantVectorSource
from pydrake.systems.rendering import MultibodyPositionToGeometryPose

from vhdrake import exploration as ex
from vhdrake import objects
from vhdrake.core.contact import contacts_to_arrays
from vhdrake.surface.estimate import GpisParams, mesh_bounds
from vhdrake.systems.estimators.gpis_estimator import AddGpisEstimator
from vhdrake.systems.planners.exploration_planner import ExplorationPlanner, PlannerParams
from vhdrake.systems.sensors.fingertip_tactile_sensor import (
    FingertipTactileSensor,
    TactileSensorParams,
)

FINGERTIP_STATE_SIZE = 9  # [q_WF (w, x, y, z), p_WF (3), distance m, rotation rad]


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
        R = _rotation(x[:4])
        R = ex.rotation_from_vector(w * dt) @ R
        x[:4] = RotationMatrix(R).ToQuaternion().wxyz()
        x[4:7] += v * dt
        x[7] += float(np.linalg.norm(v)) * dt
        x[8] += float(np.linalg.norm(w)) * dt
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(x)

    def _calc_q(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._state_index).value()[:7])

    def _calc_X(self, context: Context, output: AbstractValue) -> None:
        x = context.get_discrete_state(self._state_index).value()
        output.set_value(RigidTransform(RotationMatrix(_rotation(x[:4])), x[4:7]))

    def _calc_odometry(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._state_index).value()[7:9])


def _rotation(wxyz) -> np.ndarray:
    from pydrake.common.eigen_geometry import Quaternion

    q = np.asarray(wxyz, dtype=np.float64)
    return RotationMatrix(Quaternion(q / np.linalg.norm(q))).matrix()


@dataclass(kw_only=True)
class ExplorationSimParams:
    """One exploration scenario (units in comments)."""

    object_name: str = "sphere"  # object library name (vhdrake.objects.load)
    collision: str = "coacd"  # mesh objects' collision geometry: "coacd" or "convex_hull"
    object_position: tuple[float, float, float] = (0.0, 0.0, 0.0)  # CoM in W, m
    workspace_half_extent: float = 1.0  # the object's CoM must lie in this cube around 0, m
    fingertip_radius: float = 0.005  # m (sphere standing in for the 18 × 18 × 8 mm sensor)
    time_step: float = 0.008  # s; at v0 = 8 cm/s the fingertip moves 0.64 mm per step
    start_margin: float = 0.08  # start this far outside the object's bounding sphere, m
    r_E: float = 0.02  # explored radius around each contact (§3.6.1), m
    explored_target: float = 0.8  # stop at this explored fraction
    patience: int = 10  # stop after this many touches without new explored surface
    max_contacts: int = 150  # safety stop
    max_distance: float = 15.0  # safety stop on the path length, m
    estimator_period: float = 0.05  # GPIS refit check period, s (the planner waits for it)
    coverage_samples: int = 3000  # ground-truth surface samples for E_n (eq 3.49)
    final_mesh_spacing: float = 0.004  # grid of the final estimate's mesh for the RMSE, m
    # GPIS of the exploration: thin plate with R = max(30 cm, 2 × data extent), coarse mesh
    # for display. R near the data extent (eq 3.44) lets the estimate grow spurious sheets a
    # few cm from clustered early contacts and bulge over unexplored patches; and with R
    # just above the extent one eigenvalue of the indefinite joint covariance crosses zero
    # and the far field blows up (sheets at the grid box on the pitcher). With R ≥ 2 × extent
    # the gradient-gradient block 6(R − 2d) is positive for every pair (README).
    gpis: GpisParams = field(
        default_factory=lambda: GpisParams(mesh_resolution=24, radius_min=0.3, radius_factor=2.0)
    )
    planner: PlannerParams = field(default_factory=PlannerParams)
    sensor: TactileSensorParams = field(default_factory=TactileSensorParams)


@dataclass
class ExplorationResult:
    """Metrics of one run (Table 3.5) plus the progress curve (Fig 3.31)."""

    object_name: str
    strategy: str
    seed: int
    termination: str  # "explored", "stuck", "max_contacts", "max_distance" or "max_time"
    distance: float  # path length of the fingertip, m
    rotation_deg: float  # accumulated fingertip rotation, degrees
    num_contacts: int
    explored: float  # final explored fraction
    surface_rmse: float  # final estimate's largest connected part vs ground truth, m (NaN: none)
    surface_rmse_all: float  # the same with every part of the estimate mesh, m
    prediction_error: float  # mean ‖predicted target − actual touch‖, m
    recoveries: int  # HANDLENOCONTACT calls
    surface_area: float  # ground-truth area, m²
    wall_time: float  # s
    progress: list = field(default_factory=list)  # [(distance m, explored fraction)] per touch
    contacts: list = field(default_factory=list)  # [[x, y, z, nx, ny, nz]] per touch

    def to_dict(self) -> dict:
        return asdict(self)


class ExplorationSim:
    """The exploration diagram for one object, built once; :meth:`run` resets and explores."""

    def __init__(self, params: ExplorationSimParams | None = None, meshcat=None):
        self.params = p = params or ExplorationSimParams()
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
        rng = np.random.default_rng(12345)
        samples, _ = objects.sample_surface(self.object, p.coverage_samples, rng)
        self._truth_W = samples + p_WO
        self._bounding_radius = float(np.max(np.linalg.norm(self.object.mesh.vertices, axis=1)))
        self._build(meshcat)

    # ----------------------------------------------------------------------------- building
    def _build(self, meshcat) -> None:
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
        self._plant = plant  # geometry description only; not part of the diagram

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
            from vhdrake.visualization import add_exploration_visualization

            add_exploration_visualization(
                builder,
                meshcat,
                self.object,
                self.X_WO,
                kin,
                sensor,
                estimator,
                planner,
                p.fingertip_radius,
            )
        self.diagram = builder.Build()
        self.diagram.set_name("exploration")
        self.kinematics, self.sensor, self.estimator, self.planner = kin, sensor, estimator, planner
        self.simulator = Simulator(self.diagram)
        self._default_context = self.diagram.CreateDefaultContext()

    # ------------------------------------------------------------------------------ running
    def start_pose(self, seed: int) -> RigidTransform:
        """A seeded start: uniformly on a sphere around the CoM, ``start_margin`` outside the
        object's bounding sphere, fingertip z pointing away from the object."""
        rng = np.random.default_rng([int(seed), 99])
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        p_WF = self.X_WO.translation() + (self._bounding_radius + self.params.start_margin) * d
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

    def explored_fraction(self, contacts_p) -> float:
        return ex.explored_fraction(self._truth_W, contacts_p, self.params.r_E)

    def run(
        self,
        strategy: str = "igef",
        seed: int = 0,
        start_pose: RigidTransform | None = None,
        max_time: float | None = None,
        realtime_rate: float = 0.0,
    ) -> ExplorationResult:
        """One exploration to termination (or ``max_time`` simulated seconds)."""
        ex.check_strategy(strategy)
        p = self.params
        X_WF = start_pose if start_pose is not None else self.start_pose(seed)
        self.check_start(X_WF)
        t_wall = time.perf_counter()
        context = self.simulator.get_mutable_context()
        context.SetTimeStateAndParametersFrom(self._default_context)
        diagram = self.diagram
        self.kinematics.set_pose(self.kinematics.GetMyMutableContextFromRoot(context), X_WF)
        self.planner.set_run(self.planner.GetMyMutableContextFromRoot(context), seed, strategy)
        self.sensor.set_seed(self.sensor.GetMyMutableContextFromRoot(context), seed)
        monitor = ex.TerminationMonitor(target=p.explored_target, patience=p.patience)
        kin_ctx = self.kinematics.GetMyContextFromRoot(context)
        sensor_ctx = self.sensor.GetMyContextFromRoot(context)
        progress: list[tuple[float, float]] = []
        outcome = {"termination": "max_time", "n": 0}

        def _monitor(root_context):
            contacts = self.sensor.contacts_output_port().Eval(sensor_ctx)
            dist = float(self.kinematics.odometry_output_port().Eval(kin_ctx)[0])
            if len(contacts) > outcome["n"]:
                outcome["n"] = len(contacts)
                cp, _ = contacts_to_arrays(contacts)
                frac = self.explored_fraction(cp)
                progress.append((dist, frac))
                why = monitor.update(frac)
                if why is None and len(contacts) >= p.max_contacts:
                    why = "max_contacts"
                if why is not None:
                    outcome["termination"] = why
                    return EventStatus.ReachedTermination(self.diagram, why)
            if dist > p.max_distance:
                outcome["termination"] = "max_distance"
                return EventStatus.ReachedTermination(self.diagram, "max_distance")
            return EventStatus.DidNothing()

        self.simulator.set_monitor(_monitor)
        self.simulator.set_target_realtime_rate(realtime_rate)
        self.simulator.Initialize()
        horizon = max_time if max_time is not None else 10.0 * p.max_distance / p.planner.v0
        self.simulator.AdvanceTo(context.get_time() + horizon)
        self.simulator.clear_monitor()
        del diagram
        return self._result(strategy, seed, outcome["termination"], progress, t_wall)

    def final_estimate_mesh(self):
        """The estimate of every contact made (the estimator's output lags the last contact
        by up to ``estimator_period``), meshed at ``final_mesh_spacing`` over the contacts' box."""
        context = self.simulator.get_context()
        est = self.estimator.current_estimate(self.estimator.GetMyContextFromRoot(context))
        if est.gpis is None:
            return None, est
        bounds = mesh_bounds(est.gpis.contact_points, self.params.gpis.mesh_padding)
        res = np.clip(
            np.ceil((bounds[1] - bounds[0]) / self.params.final_mesh_spacing).astype(int), 8, 96
        )
        try:
            return est.gpis.mesh(bounds, res), est
        except ValueError:
            return None, est

    def _result(self, strategy, seed, termination, progress, t_wall) -> ExplorationResult:
        from vhdrake.experiments.metrics import surface_error

        context = self.simulator.get_context()
        odo = self.kinematics.odometry_output_port().Eval(
            self.kinematics.GetMyContextFromRoot(context)
        )
        contacts = self.sensor.contacts_output_port().Eval(
            self.sensor.GetMyContextFromRoot(context)
        )
        status = self.planner.status_output_port().Eval(self.planner.GetMyContextFromRoot(context))
        cp, cn = contacts_to_arrays(contacts)
        mesh, _ = self.final_estimate_mesh()
        rmse = rmse_all = math.nan
        if mesh is not None and len(mesh.faces):
            truth = self.object.mesh.copy()
            truth.apply_translation(self.X_WO.translation())
            rmse_all = surface_error(mesh, truth, n_samples=2000).rmse
            # The object is the largest connected part; small detached sheets are artefacts of
            # the thin-plate GPIS far from the contacts (planner-side post-processing).
            parts = mesh.split(only_watertight=False)
            main = max(parts, key=lambda m: m.area) if len(parts) > 1 else mesh
            rmse = surface_error(main, truth, n_samples=2000).rmse
        preds = status.predictions
        pred_err = float(np.mean([np.linalg.norm(t - c) for t, c in preds])) if preds else math.nan
        return ExplorationResult(
            object_name=self.params.object_name,
            strategy=strategy,
            seed=int(seed),
            termination=termination,
            distance=float(odo[0]),
            rotation_deg=float(np.degrees(odo[1])),
            num_contacts=len(contacts),
            explored=self.explored_fraction(cp) if len(cp) else 0.0,
            surface_rmse=float(rmse),
            surface_rmse_all=float(rmse_all),
            prediction_error=pred_err,
            recoveries=int(status.recoveries),
            surface_area=float(self.object.mesh.area),
            wall_time=time.perf_counter() - t_wall,
            progress=[list(map(float, x)) for x in progress],
            contacts=np.hstack([cp, cn]).round(6).tolist() if len(cp) else [],
        )


def exploration_gpis(radius_min: float | None = None, radius_factor: float | None = None):
    """The exploration's :class:`GpisParams` (``ExplorationSimParams().gpis``) with its
    thin-plate R = max(radius_min (m), radius_factor × extent) overridden where not None."""
    gpis = ExplorationSimParams().gpis
    if radius_min is not None:
        gpis = replace(gpis, radius_min=float(radius_min))
    if radius_factor is not None:
        gpis = replace(gpis, radius_factor=float(radius_factor))
    return gpis


class ExplorationWorker:
    """Worker for :mod:`vhdrake.experiments.runner`: one exploration per task, diagrams cached per object.

    Task: ``{"object": name, "strategy": "rnd"|"gpv"|"igef", "seed": int,
    "igef": {IgefParams overrides}}`` (``igef`` optional). Returns
    :meth:`ExplorationResult.to_dict`. ``gpis_radius_min`` (m) and ``gpis_radius_factor``
    override the thin-plate R = max(radius_min, radius_factor × extent) of every task's GPIS.
    """

    def __init__(
        self,
        collision: str = "coacd",
        max_contacts: int = 150,
        max_distance: float = 10.0,
        cache_size: int = 4,
        gpis_radius_min: float | None = None,
        gpis_radius_factor: float | None = None,
    ):
        self._base = dict(collision=collision, max_contacts=max_contacts, max_distance=max_distance)
        self._base["gpis"] = exploration_gpis(gpis_radius_min, gpis_radius_factor)
        self._cache_size = cache_size
        self._sims: dict[tuple, ExplorationSim] = {}

    def simulation(self, name: str, igef: dict | None = None) -> ExplorationSim:
        import json

        key = (name, json.dumps(igef or {}, sort_keys=True))
        if key not in self._sims:
            if len(self._sims) >= self._cache_size:
                self._sims.pop(next(iter(self._sims)))
            planner = PlannerParams(igef=ex.IgefParams(**(igef or {})))
            params = ExplorationSimParams(object_name=name, planner=planner, **self._base)
            self._sims[key] = ExplorationSim(params)
        return self._sims[key]

    def run(self, task: dict) -> dict:
        unknown = set(task) - {"object", "strategy", "seed", "igef"}
        if unknown:
            raise ValueError(f"task: unknown keys {sorted(unknown)}")
        sim = self.simulation(task["object"], task.get("igef"))
        return sim.run(task["strategy"], int(task["seed"])).to_dict()
