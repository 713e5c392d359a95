"""The simulated ARMAR-6 station: scenario, building, wiring helpers and pipelines.

* :mod:`~vhdrake.station.scenario` — the kw-only config dataclasses of a scenario (YAML under
  ``vhdrake/station/scenarios/``), :func:`load_scenario` (defaults ← file ← text), checks and dump.
* :mod:`~vhdrake.station.build` — :func:`MakeVhStation`, which returns a :class:`VhStation`
  (a Diagram with typed handles: ``plant()``, ``scene_graph()``, ``info``), and
  :func:`fix_station_inputs`.
* :mod:`~vhdrake.station.wiring` — S1 on the station: :func:`AddObjectCloudExtractor`,
  :func:`LookAtObject`.
* :mod:`~vhdrake.station.touch_exploration`, :mod:`~vhdrake.station.grasp_scene`,
  :mod:`~vhdrake.station.fingertip_exploration` — the pipelines built on them.
"""

from vhdrake.station.build import MakeVhStation, StationInfo, VhStation, fix_station_inputs
from vhdrake.station.scenario import (
    SCENARIO_DIR,
    CameraConfig,
    ControllerConfig,
    HandConfig,
    ObjectConfig,
    RobotConfig,
    Scenario,
    TableConfig,
    WristFtConfig,
    camera_info,
    load_scenario,
    scenario_to_yaml,
    validate_scenario,
)

__all__ = [
    "SCENARIO_DIR",
    "CameraConfig",
    "ControllerConfig",
    "HandConfig",
    "MakeVhStation",
    "ObjectConfig",
    "RobotConfig",
    "Scenario",
    "StationInfo",
    "TableConfig",
    "VhStation",
    "WristFtConfig",
    "camera_info",
    "fix_station_inputs",
    "load_scenario",
    "scenario_to_yaml",
    "validate_scenario",
]
