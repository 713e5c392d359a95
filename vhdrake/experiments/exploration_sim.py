"""The simulated tactile exploration benchmark harness (thesis §3.6.1, Table 3.5).

:class:`ExplorationSim` wraps the free-fingertip diagram of
:mod:`vhdrake.station.fingertip_exploration` (built once per object) and runs explorations by
resetting the context: ``run(strategy, seed)`` → :class:`ExplorationResult` (Table 3.5
metrics). The harness — never the planner — uses the ground truth for termination (≥ 80 % of
the surface within r_E = 2 cm of a contact, or 10 touches without new explored surface) and
for the metrics.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

from vhdrake import exploration as ex
from vhdrake import objects
from vhdrake.core.contact import contacts_to_arrays
from vhdrake.experiments.metrics import surface_rmse_of_parts
from vhdrake.station.fingertip_exploration import (
    FingertipExploration,
    FingertipExplorationParams,
)
from vhdrake.surface.estimate import mesh_bounds


@dataclass(kw_only=True)
class ExplorationSimParams:
    """One exploration benchmark scenario: the diagram's ``scene`` plus the harness's
    termination and metric settings (units in comments)."""

    scene: FingertipExplorationParams = field(default_factory=FingertipExplorationParams)
    r_E: float = 0.02  # explored radius around each contact (§3.6.1), m
    explored_target: float = 0.8  # stop at this explored fraction
    patience: int = 10  # stop after this many touches without new explored surface
    max_contacts: int = 150  # safety stop
    max_distance: float = 15.0  # safety stop on the path length, m
    coverage_samples: int = 3000  # ground-truth surface samples for E_n (eq 3.49)
    final_mesh_spacing: float = 0.004  # grid of the final estimate's mesh for the RMSE, m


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
    """The exploration diagram for one object, built once; :meth:`run` resets and explores.

    ``station`` is the :class:`FingertipExploration` (diagram and systems); ``X_WO`` the
    object's pose in W."""

    def __init__(self, params: ExplorationSimParams | None = None, meshcat: Meshcat | None = None):
        self.params = params or ExplorationSimParams()
        self.station = FingertipExploration(self.params.scene, meshcat)
        self.object, self.X_WO = self.station.object, self.station.X_WO
        rng = np.random.default_rng(12345)
        samples, _ = objects.sample_surface(self.object, self.params.coverage_samples, rng)
        self._truth_W = samples + self.X_WO.translation()
        self.simulator = Simulator(self.station.diagram)
        self._default_context = self.station.diagram.CreateDefaultContext()

    def start_pose(self, seed: int) -> RigidTransform:
        """The seeded start pose of :meth:`FingertipExploration.start_pose`."""
        return self.station.start_pose(seed)

    def explored_fraction(self, contacts_p) -> float:
        """Share of the ground-truth surface samples within r_E of a contact (eq 3.49)."""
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
        p, station = self.params, self.station
        X_WF = start_pose if start_pose is not None else station.start_pose(seed)
        t_wall = time.perf_counter()
        context = self.simulator.get_mutable_context()
        context.SetTimeStateAndParametersFrom(self._default_context)
        station.set_run(context, X_WF, seed, strategy)  # checks the strategy and the start
        monitor = ex.TerminationMonitor(target=p.explored_target, patience=p.patience)
        kin_ctx = station.kinematics.GetMyContextFromRoot(context)
        sensor_ctx = station.sensor.GetMyContextFromRoot(context)
        progress: list[tuple[float, float]] = []
        outcome = {"termination": "max_time", "n": 0}

        def _monitor(root_context):
            contacts = station.sensor.contacts_output_port().Eval(sensor_ctx)
            dist = float(station.kinematics.odometry_output_port().Eval(kin_ctx)[0])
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
                    return EventStatus.ReachedTermination(station.diagram, why)
            if dist > p.max_distance:
                outcome["termination"] = "max_distance"
                return EventStatus.ReachedTermination(station.diagram, "max_distance")
            return EventStatus.DidNothing()

        self.simulator.set_monitor(_monitor)
        self.simulator.set_target_realtime_rate(realtime_rate)
        self.simulator.Initialize()
        horizon = max_time if max_time is not None else 10.0 * p.max_distance / p.scene.planner.v0
        self.simulator.AdvanceTo(context.get_time() + horizon)
        self.simulator.clear_monitor()
        return self._result(strategy, seed, outcome["termination"], progress, t_wall)

    def final_estimate_mesh(self):
        """The estimate of every contact made (the estimator's output lags the last contact
        by up to ``estimator_period``), meshed at ``final_mesh_spacing`` over the contacts' box."""
        context = self.simulator.get_context()
        estimator = self.station.estimator
        est = estimator.current_estimate(estimator.GetMyContextFromRoot(context))
        if est.gpis is None:
            return None, est
        bounds = mesh_bounds(est.gpis.contact_points, self.params.scene.gpis.mesh_padding)
        res = np.clip(
            np.ceil((bounds[1] - bounds[0]) / self.params.final_mesh_spacing).astype(int), 8, 96
        )
        try:
            return est.gpis.mesh(bounds, res), est
        except ValueError:
            return None, est

    def _result(self, strategy, seed, termination, progress, t_wall) -> ExplorationResult:
        context = self.simulator.get_context()
        kin, sensor, planner = self.station.kinematics, self.station.sensor, self.station.planner
        odo = kin.odometry_output_port().Eval(kin.GetMyContextFromRoot(context))
        contacts = sensor.contacts_output_port().Eval(sensor.GetMyContextFromRoot(context))
        status = planner.status_output_port().Eval(planner.GetMyContextFromRoot(context))
        cp, cn = contacts_to_arrays(contacts)
        mesh, _ = self.final_estimate_mesh()
        rmse = rmse_all = math.nan
        if mesh is not None and len(mesh.faces):
            truth = self.object.mesh.copy()
            truth.apply_translation(self.X_WO.translation())
            rmse, rmse_all = surface_rmse_of_parts(mesh, truth, n_samples=2000)
        preds = status.predictions
        pred_err = float(np.mean([np.linalg.norm(t - c) for t, c in preds])) if preds else math.nan
        return ExplorationResult(
            object_name=self.params.scene.object_name,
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
