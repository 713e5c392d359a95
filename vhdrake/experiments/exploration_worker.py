"""The exploration benchmark as a runner worker: one :class:`ExplorationTask` → Table 3.5 metrics.

Used by ``apps/bench_exploration.py`` and ``apps/tune_exploration.py`` through
:func:`vhdrake.experiments.runner.run_tasks` as
``"vhdrake.experiments.exploration_worker:ExplorationWorker"``.
"""

from __future__ import annotations

import json
from dataclasses import replace

from vhdrake import exploration as ex
from vhdrake.experiments.exploration_sim import ExplorationSim, ExplorationSimParams
from vhdrake.experiments.tasks import ExplorationTask
from vhdrake.station.fingertip_exploration import FingertipExplorationParams
from vhdrake.surface.estimate import GpisParams
from vhdrake.systems.planners.exploration_planner import PlannerParams


def exploration_gpis(
    radius_min: float | None = None, radius_factor: float | None = None
) -> GpisParams:
    """The exploration's :class:`GpisParams` (``FingertipExplorationParams().gpis``) with its
    thin-plate R = max(radius_min (m), radius_factor × extent) overridden where not None."""
    gpis = FingertipExplorationParams().gpis
    if radius_min is not None:
        gpis = replace(gpis, radius_min=float(radius_min))
    if radius_factor is not None:
        gpis = replace(gpis, radius_factor=float(radius_factor))
    return gpis


class ExplorationWorker:
    """One exploration per :class:`ExplorationTask` (or its dict); diagrams cached per object.

    Returns :meth:`ExplorationResult.to_dict`. ``gpis_radius_min`` (m) and
    ``gpis_radius_factor`` override the thin-plate R = max(radius_min, radius_factor × extent)
    of every task's GPIS; ``max_distance`` (m) and ``max_contacts`` are the safety stops;
    ``cache_size`` diagrams are kept (one per object and IGEF override).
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
        self._collision = collision
        self._stops = dict(max_contacts=max_contacts, max_distance=max_distance)
        self._gpis = exploration_gpis(gpis_radius_min, gpis_radius_factor)
        self._cache_size = cache_size
        self._sims: dict[tuple, ExplorationSim] = {}

    def simulation(self, name: str, igef: dict | None = None) -> ExplorationSim:
        """The (cached) harness of object ``name`` with IgefParams overrides ``igef``."""
        key = (name, json.dumps(igef or {}, sort_keys=True))
        if key not in self._sims:
            if len(self._sims) >= self._cache_size:
                self._sims.pop(next(iter(self._sims)))
            scene = FingertipExplorationParams(
                object_name=name,
                collision=self._collision,
                gpis=self._gpis,
                planner=PlannerParams(igef=ex.IgefParams(**(igef or {}))),
            )
            self._sims[key] = ExplorationSim(ExplorationSimParams(scene=scene, **self._stops))
        return self._sims[key]

    def run(self, task: ExplorationTask | dict) -> dict:
        task = ExplorationTask.from_dict(task)
        sim = self.simulation(task.object, task.igef)
        return sim.run(task.strategy, int(task.seed)).to_dict()
