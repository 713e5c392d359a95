"""Benchmark tasks: one run's description, handed by :mod:`vhdrake.experiments.runner` to a worker.

A task is a kw-only dataclass. :meth:`Task.to_dict` is its JSON form, stored with each result
line and keyed by the runner (``runner.task_key``): required fields are always written,
fields with a default only when they differ from it — so the key of a task stays the same as
new optional fields are added, and results written before stay resumable.
:meth:`Task.from_dict` reads it back and names any unknown key.
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import MISSING, dataclass
from typing import Any

from vhdrake import exploration as ex
from vhdrake.core import cli
from vhdrake.grasping.rating import RATER_NAMES
from vhdrake.robot.hand_contact import HAND_CONTACTS
from vhdrake.systems.supervisors.grasp_supervisor_params import (
    FULL_PITCH,
    PITCH_FALLBACK,
    GraspSupervisorParams,
)


@dataclass(frozen=True, kw_only=True)
class Task:
    """Base of the benchmark tasks: JSON round trip (see the module docstring)."""

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: required fields, and the others where they differ from their default."""
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            default = f.default_factory() if f.default_factory is not MISSING else f.default
            if f.default is MISSING and f.default_factory is MISSING or value != default:
                out[f.name] = value
        return out

    @classmethod
    def from_dict(cls, data):
        """The task of ``data`` (a :meth:`to_dict` result, or already a task of this class)."""
        if isinstance(data, cls):
            return data
        if not isinstance(data, dict):
            raise TypeError(f"task: expected a {cls.__name__} or a dict, got {data!r}")
        names = {f.name for f in dataclasses.fields(cls)}
        if unknown := sorted(set(data) - names):
            raise ValueError(f"task: unknown keys {unknown} (known: {sorted(names)})")
        return cls(**data)


def check_near_rigid_threshold(beta) -> None:
    """Raises ValueError unless ``beta`` is None or a finite number ≥ 0: SAP's near-rigid
    threshold (``MultibodyPlantConfig.sap_near_rigid_threshold``, dimensionless; a contact
    whose time scale is below β × the time step is softened)."""
    ok = beta is None or (
        isinstance(beta, int | float) and not isinstance(beta, bool) and 0 <= beta < float("inf")
    )
    if not ok:
        raise ValueError(f"near_rigid_threshold: expected a number ≥ 0 or None, got {beta!r}")


def check_hand_contact(contact) -> None:
    """Raises ValueError unless ``contact`` is one of :data:`HAND_CONTACTS` (the hand–object
    contact model of the station, ``HandConfig.contact``)."""
    if contact not in HAND_CONTACTS:
        raise ValueError(f"hand_contact: expected one of {HAND_CONTACTS}, got {contact!r}")


def add_contact_model_arguments(parser: argparse.ArgumentParser) -> None:
    """``--near_rigid_threshold`` and ``--hand_contact``: the contact model of the tasks'
    station (the fields of :class:`ExecutionTask` and :class:`LabelTask` of the same names)."""
    parser.add_argument(
        "--near_rigid_threshold",
        type=cli.nonnegative_float,
        default=None,
        help="SAP's near-rigid threshold β of the plant (the scenario's: 1)",
    )
    parser.add_argument(
        "--hand_contact",
        choices=HAND_CONTACTS,
        default="point",
        help="hand–object contact: the rigid capsules' point contacts or compliant "
        "hydroelastic pads",
    )


@dataclass(frozen=True, kw_only=True)
class ExplorationTask(Task):
    """One free-fingertip exploration (``vhdrake.experiments.exploration_worker``)."""

    object: str  # object library name (vhdrake.objects.load)
    strategy: str  # next-best-touch strategy: "rnd", "gpv" or "igef"
    seed: int  # seeds the start pose, the tactile noise and the planner (no unit)
    igef: dict[str, float] | None = None  # IgefParams overrides (their units); None: defaults

    def __post_init__(self):
        ex.check_strategy(self.strategy)
        if self.igef is not None and not isinstance(self.igef, dict):
            raise ValueError(f"igef: expected a dict of IgefParams fields, got {self.igef!r}")


CANDIDATE_INPUTS = ("station", "standin")
CANDIDATE_PLAN_ON = ("estimate", "ground_truth")


@dataclass(frozen=True, kw_only=True)
class CandidateTask(Task):
    """One grasp-candidate scene of the Fig 4.6 baseline (``experiments.candidate_worker``)."""

    object: str  # library name or mesh file path (vhdrake.objects.load)
    orientation: int  # index of the scene's random yaw (no unit)
    seed: int  # with ``orientation`` seeds the yaw, the sensing and the planner (no unit)
    num_candidates: int  # grasp candidates planned on the estimate (count)
    n_samples: int  # pose perturbations per P(FC) label (count)
    inputs: str = "station"  # S1/S2 from the station ("station") or geometric stand-ins ("standin")
    plan_on: str = "estimate"  # plan on the GPIS "estimate" or the true mesh ("ground_truth")
    n_touches: int = 1  # touches on the unseen back (S2, count)
    n_visual: int = 100  # visual points of the "standin" inputs (count)
    table: bool = True  # plan and label with the table top as an obstacle for the hand
    planner: dict | None = None  # PlannerParams overrides (their units); None: defaults
    # S2 and the fused estimate with the scene priors (support plane and contacts, the camera's
    # free space, R ≥ 0.3 m; station.grasp_scene.prior_gpis, as bench_fusion --priors)
    priors: bool = False

    def __post_init__(self):
        if self.inputs not in CANDIDATE_INPUTS:
            raise ValueError(f"inputs: expected one of {CANDIDATE_INPUTS}, got {self.inputs!r}")
        if self.plan_on not in CANDIDATE_PLAN_ON:
            raise ValueError(f"plan_on: expected one of {CANDIDATE_PLAN_ON}, got {self.plan_on!r}")
        for name in ("num_candidates", "n_samples", "n_touches", "n_visual"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"{name}: expected a count ≥ 0, got {v!r}")
        if not isinstance(self.priors, bool):
            raise ValueError(f"priors: expected a bool, got {self.priors!r}")
        if self.planner is not None and not isinstance(self.planner, dict):
            raise ValueError(
                f"planner: expected a dict of PlannerParams fields, got {self.planner!r}"
            )


EXECUTION_CLOSE = ("coordinated", "naive")
# diagnostics: the label on the true mesh (vhdrake.grasping.rating.GroundTruthRater)
ORACLE_RATERS = ("oracle", "oracle_env", "oracle_env_first")
EXECUTION_RATERS = RATER_NAMES + ORACLE_RATERS  # rater_by_name's, then the oracles


@dataclass(frozen=True, kw_only=True)
class ExecutionTask(Task):
    """One placement of one object grasped by the whole station pipeline, S1–S6
    (``experiments.execution_worker``), with up to ``attempts`` runs."""

    object: str  # robot-validation label (objects.ROBOT_VALIDATION_SET) or library name
    placement: int  # index of the random placement (xy offset, yaw; no unit)
    seed: int  # with ``placement`` seeds the placement and each attempt's run (no unit)
    close: str = "coordinated"  # grasp trajectory: "coordinated" or "naive" key points
    rater: str = "epsilon"  # "epsilon" (ε baseline), "robust" (P(FC) on the estimate),
    # "robust_env" (its P(FC_env)), "learned", "learned_env" (the network's P(FC_env) head),
    # "robust_env_first" / "learned_env_first" (both labels, grasping.rating.envelope_first),
    # or the diagnostics "oracle", "oracle_env", "oracle_env_first" (the label on the true
    # mesh: an upper bound)
    num_touches: int = 1  # S2 touches on the unseen back (count)
    attempts: int = 2  # runs at most, a fresh one (next seed) after a failed lift (count)
    max_time: float = 120.0  # simulated time per run (s)
    num_candidates: int = 500  # S4 grasp candidates (count)
    top_only: bool = True  # only top grasps are offered to the arm, as on the robot (§4.5.6)
    min_tilt: float | None = None  # deg: also drop grasps this close to straight down
    # S2 and the fused estimate with the scene priors (StationGrasping(priors=True), as
    # bench_fusion --priors)
    priors: bool = False
    # m: the descent goes on through the grasp pose until the wrist F/T feels contact, at
    # most this far beyond it (GraspSupervisorParams.descend_to_contact); None: it ends at
    # the trajectory's start pose
    descend_to_contact: float | None = None
    # S4 plans robust_pool × num_candidates and keeps the most robust on the estimate
    # (PlannerParams.robust_pool; 1: off)
    robust_pool: int = 1
    # S4 also plans the footprint family and the rating tries it first
    # (StationGrasping(footprint=True))
    footprint: bool = False
    # FILTER also tries half and no wrist pitch where the arm cannot reach the coordinated
    # trajectory's pitched start (GraspSupervisorParams.pitch_scales = PITCH_FALLBACK)
    pitch_fallback: bool = False
    # SAP's near-rigid threshold β of the station's plant (check_near_rigid_threshold); None:
    # the scenario's
    near_rigid_threshold: float | None = None
    # the hand–object contact model: "point" (rigid capsules) or "hydroelastic" (compliant
    # pads, vhdrake.robot.hand_contact)
    hand_contact: str = "point"

    def __post_init__(self):
        check_near_rigid_threshold(self.near_rigid_threshold)
        check_hand_contact(self.hand_contact)
        for name in ("top_only", "priors", "footprint", "pitch_fallback"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name}: expected a bool, got {getattr(self, name)!r}")
        self.supervisor_params()  # min_tilt, descend_to_contact: the supervisor's checks
        if self.close not in EXECUTION_CLOSE:
            raise ValueError(f"close: expected one of {EXECUTION_CLOSE}, got {self.close!r}")
        if self.rater not in EXECUTION_RATERS:
            raise ValueError(f"rater: expected one of {EXECUTION_RATERS}, got {self.rater!r}")
        for name, low in (
            ("placement", 0),
            ("num_touches", 0),
            ("attempts", 1),
            ("robust_pool", 1),
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"{name}: expected an integer ≥ {low}, got {v!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed: expected an integer ≥ 0, got {self.seed!r}")
        c = self.num_candidates
        if isinstance(c, bool) or not isinstance(c, int) or c < 1:
            raise ValueError(f"num_candidates: expected an integer ≥ 1, got {c!r}")
        if not (isinstance(self.max_time, int | float) and 0 < self.max_time < float("inf")):
            raise ValueError(f"max_time: expected a positive time in s, got {self.max_time!r}")

    def supervisor_params(self) -> GraspSupervisorParams:
        """The grasp supervisor's parameters of this task."""
        return GraspSupervisorParams(
            top_only=self.top_only,
            min_tilt=self.min_tilt,
            descend_to_contact=self.descend_to_contact,
            pitch_scales=PITCH_FALLBACK if self.pitch_fallback else FULL_PITCH,
        )


@dataclass(frozen=True, kw_only=True)
class LabelTask(Task):
    """One grasp candidate, planned and labelled on the true mesh, executed with physics on
    the station (``experiments.label_validity``): does its P(FC) label predict the lift?"""

    object: str  # robot-validation label (objects.ROBOT_VALIDATION_SET) or library name
    placement: int  # index of the random placement (xy offset, yaw; no unit)
    seed: int  # with ``placement`` seeds the placement, the planner and the labels (no unit)
    slot: int  # which of the placement's sampled candidates (0 … per_placement − 1; count)
    per_placement: int  # candidates sampled per placement, stratified by P(FC) (count)
    num_candidates: int = 200  # planned per placement before sampling (count)
    n_samples: int = 16  # pose perturbations per P(FC) label (count)
    close: str = "coordinated"  # grasp trajectory: "coordinated" or "naive" key points
    max_motor_force: float | None = None  # N, each hand motor's limit; None: the scenario's
    near_rigid_threshold: float | None = None  # SAP's β (as in ExecutionTask); None: scenario's
    hand_contact: str = "point"  # the hand–object contact model (as in ExecutionTask)

    def __post_init__(self):
        check_near_rigid_threshold(self.near_rigid_threshold)
        check_hand_contact(self.hand_contact)
        if self.close not in EXECUTION_CLOSE:
            raise ValueError(f"close: expected one of {EXECUTION_CLOSE}, got {self.close!r}")
        f = self.max_motor_force
        if f is not None and not (isinstance(f, int | float) and 0 < f < float("inf")):
            raise ValueError(f"max_motor_force: expected a force > 0 N or None, got {f!r}")
        for name, low in (
            ("placement", 0),
            ("seed", 0),
            ("slot", 0),
            ("per_placement", 1),
            ("num_candidates", 1),
            ("n_samples", 1),
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"{name}: expected an integer ≥ {low}, got {v!r}")
        if self.slot >= self.per_placement:
            raise ValueError(
                f"slot: expected < per_placement ({self.per_placement}), got {self.slot}"
            )


FOOTPRINT_CLOSE = ("descend", "naive", "coordinated")  # experiments.footprint_worker.KEY_POINTS


@dataclass(frozen=True, kw_only=True)
class FootprintTask(Task):
    """One footprint grasp (``grasping.footprint``) on the object's true footprint at one
    placement, labelled on the true mesh and executed with physics
    (``experiments.footprint_worker``): does it lift, and do its labels say so?"""

    object: str  # robot-validation label (objects.ROBOT_VALIDATION_SET) or library name
    placement: int  # index of the random placement (xy offset, yaw; no unit)
    seed: int  # with ``placement`` seeds the placement and the labels (no unit)
    reach: float  # m beyond the footprint's centre along its minor axis
    depth: float  # m, the TCP below the local top
    min_height: float  # m, the lowest TCP height above the table
    preshape: str  # a pre-shape of the planner (PlannerParams.preshapes)
    close: str = "descend"  # the last 5 cm down to the pose, then close; or naive/coordinated

    def __post_init__(self):
        if self.close not in FOOTPRINT_CLOSE:
            raise ValueError(f"close: expected one of {FOOTPRINT_CLOSE}, got {self.close!r}")
        for name in ("placement", "seed"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"{name}: expected an integer ≥ 0, got {v!r}")
        for name in ("reach", "depth", "min_height"):
            v = getattr(self, name)
            ok = isinstance(v, int | float) and not isinstance(v, bool) and 0 <= v < float("inf")
            if not ok:
                raise ValueError(f"{name}: expected a length ≥ 0 m, got {v!r}")


REACH_CONTROLLERS = ("handoff", "stall")  # experiments.reach_worker.CONTROLLERS


@dataclass(frozen=True, kw_only=True)
class ReachTask(Task):
    """One pre-grasp pose commanded to the station's Cartesian/null-space controller
    (``experiments.reach_worker``): does the arm get there?"""

    object: str  # robot-validation label (objects.ROBOT_VALIDATION_SET) or library name
    pose: int  # which of the object's planned pre-grasp poses (0 … poses − 1; count)
    poses: int  # pre-grasp poses planned per object (count)
    seed: int  # the planner's seed (no unit)
    settle: float = 8.0  # s of simulated time per pose
    controller: str = "handoff"  # "handoff" (joint-limit hand-off) or "stall" (without)

    def __post_init__(self):
        if self.controller not in REACH_CONTROLLERS:
            raise ValueError(
                f"controller: expected one of {REACH_CONTROLLERS}, got {self.controller!r}"
            )
        for name, low in (("pose", 0), ("poses", 1), ("seed", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"{name}: expected an integer ≥ {low}, got {v!r}")
        if self.pose >= self.poses:
            raise ValueError(f"pose: expected < poses ({self.poses}), got {self.pose}")
        s = self.settle
        if isinstance(s, bool) or not isinstance(s, int | float) or not 0 < s < float("inf"):
            raise ValueError(f"settle: expected a simulated time > 0 s, got {s!r}")
