"""Grasp execution on the station as a runner worker: one placement → lifted or not (S1–S6).

For an :class:`~vhdrake.experiments.tasks.ExecutionTask` the worker places the object on the
table of the main app's scenario (``grasp.yaml``: the torso raised as when looking) at a
random placement (:func:`placement`: xy uniform within
:data:`PLACEMENT_XY` m of the scenario's object xy, yaw uniform), runs the whole visuo-haptic
pipeline (:class:`vhdrake.station.grasp_pipeline.StationGrasping`: look, ``num_touches``
touches, fuse, plan, rate, grasp, lift, hold) and, where the object was not lifted, runs it
again from a fresh context with the next seed, up to ``task.attempts`` runs (the simulator
resets the object to the same placement). Each run is judged on the ground truth
(``lifted``) and by the supervisor from the wrist F/T (``verdict``).

One :class:`StationGrasping` diagram is built per (object, rater, close) and cached (the
last :data:`CACHE_SIZE`; sort tasks by object to reuse them); a placement is the run's
``X_WO``, so a diagram serves every placement, seed and touch count.

Used by ``apps/bench_execution.py`` through :func:`vhdrake.experiments.runner.run_tasks` as
``"vhdrake.experiments.execution_worker:ExecutionWorker"``.
"""

from __future__ import annotations

import copy
import time
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from vhdrake import objects
from vhdrake.control.grasp_trajectory import COORDINATED_KEY_POINTS, NAIVE_KEY_POINTS
from vhdrake.core import cli
from vhdrake.experiments.tasks import ORACLE_RATERS, ExecutionTask
from vhdrake.grasping.rating import GroundTruthRater, label_of
from vhdrake.learning.rater import rater_by_name
from vhdrake.station.grasp_pipeline import GraspRunResult, StationGrasping, set_grasp_object
from vhdrake.station.scenario import SCENARIO_DIR, Scenario, load_scenario, validate_scenario

PLACEMENT_XY = 0.03  # m: half-width of the square of random object positions
CACHE_SIZE = 4  # diagrams kept per worker (one object's 2 raters × 2 closing trajectories)
KEY_POINTS = {"coordinated": COORDINATED_KEY_POINTS, "naive": NAIVE_KEY_POINTS}
# what the grasp benchmarks' --list_objects shows (cli.add_standard_arguments) and the set
# names their --objects takes besides objects (resolve_grasp_objects)
GRASP_OBJECT_GROUPS = ("validation", *cli.LIBRARY_GROUPS)
GRASP_OBJECT_KEYWORDS = ("validation", *objects.OBJECT_SETS)


@dataclass(frozen=True, kw_only=True)
class Placement:
    """One random placement: the object's xy (W, m) and yaw (deg) on the table, and the seed
    of the first attempt's run (attempt k runs with ``run_seed + k``)."""

    xy: tuple[float, float]
    yaw_deg: float
    run_seed: int


def placement(seed: int, index: int, base_xy) -> Placement:
    """Placement ``index`` of ``seed``: xy uniform within ±:data:`PLACEMENT_XY` m of
    ``base_xy`` (W, m), yaw uniform in [0, 360) deg, and a run seed, all from one generator
    seeded by (seed, index), so every variant of a placement sees the same scene and seeds."""
    rng = np.random.default_rng([int(seed), int(index)])
    dxy = rng.uniform(-PLACEMENT_XY, PLACEMENT_XY, 2)
    yaw = float(rng.uniform(0.0, 360.0))
    run_seed = int(rng.integers(0, 2**31))
    base = np.asarray(base_xy, dtype=float).reshape(2)
    return Placement(
        xy=(float(base[0] + dxy[0]), float(base[1] + dxy[1])), yaw_deg=yaw, run_seed=run_seed
    )


def resolve_grasp_objects(names: list[str]) -> list[str]:
    """The objects of grasp tasks: robot-validation labels (``objects.ROBOT_VALIDATION_SET``)
    and their set ``validation``, and everything :func:`objects.resolve_object_names` takes
    (primitive or YCB names with the library's mass, mesh files, the sets ``test``,
    ``training`` and ``primitives``); duplicates dropped, order kept. Raises ValueError
    naming an unknown entry or a missing mesh file."""
    out: list[str] = []
    labels = list(objects.ROBOT_VALIDATION_SET)
    for raw in names:
        name = raw.strip()
        if name == "validation":
            out += labels
        elif name in objects.ROBOT_VALIDATION_SET:
            out.append(name)
        else:
            try:
                out += objects.resolve_object_names([name])
            except FileNotFoundError as err:
                raise ValueError(str(err)) from None
            except ValueError:
                raise ValueError(
                    f"unknown object {raw!r}: expected a robot-validation label {labels}, "
                    f"'validation', a set {list(objects.OBJECT_SETS)}, a primitive "
                    f"{list(objects.PRIMITIVES)}, a YCB name, id or short name, or a mesh file "
                    f"({', '.join(objects.MESH_SUFFIXES)}, m)"
                ) from None
    return list(dict.fromkeys(out))


def task_scenario(
    name: str,
    base: Scenario | None = None,
    near_rigid_threshold: float | None = None,
    hand_contact: str = "point",
) -> Scenario:
    """The main app's scenario (``grasp.yaml``; ``base`` is changed in place where given) with
    the object ``name`` (a robot-validation label or a library name,
    :func:`~vhdrake.station.grasp_pipeline.set_grasp_object`) resting on the table at the
    scenario's xy and yaw, SAP's β where given and the hand–object contact model."""
    s = base if base is not None else load_scenario(SCENARIO_DIR / "grasp.yaml")
    set_grasp_object(s, name)
    if near_rigid_threshold is not None:
        s.plant_config.sap_near_rigid_threshold = float(near_rigid_threshold)
    s.hand.contact = hand_contact
    validate_scenario(s)
    return s


def _run_record(result: GraspRunResult, seed: int, wall: float) -> dict:
    """The JSON form of one run (see :class:`ExecutionWorker`)."""
    status, chosen = result.status, result.chosen
    cand = None
    if chosen is not None:
        cand = dict(
            index=int(status.chosen),
            planner=chosen.planner,
            preshape=chosen.preshape,
            epsilon=float(chosen.epsilon),
            score=float(result.scores[status.chosen]) if len(result.scores) else None,
            approach_W=[float(x) for x in np.asarray(chosen.approach_W).reshape(3)],
        )
    touches = result.touches
    return dict(
        seed=seed,
        lifted=bool(result.lifted),
        outcome=result.outcome,
        failure=result.failure,
        object_shift_m=result.object_shift_m,
        object_rise_m=float(result.object_rise_m),
        verdict=status.verdict,
        reason=status.reason,
        weight_N=None if status.weight_N is None else float(status.weight_N),
        hand_closure=None if status.hand_closure is None else list(status.hand_closure),
        chosen=cand,
        num_candidates=len(result.candidates),
        tried=len(status.tried),
        touches=sum(t.contact is not None for t in touches),
        touch_approaches=len(touches),
        num_contacts=len(result.contacts),
        sim_time=float(result.sim_time),
        sim_s={k: float(v) for k, v in result.sim_s.items()},
        wall_s={k: float(v) for k, v in result.wall_s.items()},
        run_wall_s=wall,
        log=[(float(c.time), c.entered.value, c.note) for c in status.log],
    )


def place_oracle(grasping: StationGrasping, X_WO) -> bool:
    """Places the pipeline's :class:`GroundTruthRater` (if it rates with one, also inside
    ``FootprintFirst``) on the object's true mesh at ``X_WO`` (RigidTransform, W); returns
    whether it did."""
    rater = grasping.rating.rater
    rater = getattr(rater, "rater", rater)
    if not isinstance(rater, GroundTruthRater):
        return False
    mesh_W = grasping.station.info.object_model.mesh.copy()
    mesh_W.apply_transform(X_WO.GetAsMatrix4())
    rater.place(mesh_W)
    return True


class ExecutionWorker:
    """Builds and caches one :class:`StationGrasping` per (object, rater, close, …); runs tasks.

    A task's record: object, placement (xy, yaw), the variant, ``lifted`` (ground truth, first
    attempt), ``verdict`` (wrist F/T: held / dropped / failed), outcome, reason, the chosen
    candidate (planner, preshape, ε, score, approach in W), touches made (approaches that
    gave a contact), simulated and wall time per mode (s), the mode log as (time s, mode
    entered, note), ``lifted_within_2`` (None with 1 attempt) and every attempt's record.
    """

    def __init__(self):
        self._cache: OrderedDict[tuple, StationGrasping] = OrderedDict()
        self._base = load_scenario(SCENARIO_DIR / "grasp.yaml")

    def pipeline(self, task: ExecutionTask) -> tuple[StationGrasping, float]:
        """The cached diagram for the task's (object, rater, close, candidates) and its build
        time (s; 0 when cached)."""
        key = (task.object, task.rater, task.close, task.num_candidates, task.top_only)
        key += (task.min_tilt, task.priors, task.descend_to_contact, task.robust_pool)
        key += (task.footprint, task.pitch_fallback, task.near_rigid_threshold, task.hand_contact)
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key], 0.0
        t = time.perf_counter()
        scenario = task_scenario(
            task.object, copy.deepcopy(self._base), task.near_rigid_threshold, task.hand_contact
        )
        top = scenario.table.top_height
        if task.rater in ORACLE_RATERS:  # placed on the true mesh before each run
            rater = GroundTruthRater(support_z=top, label=label_of(task.rater, "oracle"))
        else:
            rater = rater_by_name(task.rater, top)
        grasping = StationGrasping(
            scenario,
            rater=rater,
            key_points=KEY_POINTS[task.close],
            num_candidates=task.num_candidates,
            robust_pool=task.robust_pool,
            params=task.supervisor_params(),
            priors=task.priors,
            footprint=task.footprint,
        )
        self._cache[key] = grasping
        while len(self._cache) > CACHE_SIZE:
            self._cache.popitem(last=False)
        return grasping, time.perf_counter() - t

    def run(self, task: ExecutionTask | dict) -> dict:
        task = ExecutionTask.from_dict(task)
        grasping, build_s = self.pipeline(task)
        s = grasping.scenario
        place = placement(task.seed, task.placement, self._base.object.xy)
        station = grasping.station
        X_WO = objects.resting_pose(
            station.info.object_model,
            x=place.xy[0],
            y=place.xy[1],
            z_surface=s.table.top_height,
            yaw=np.radians(place.yaw_deg),
        )
        place_oracle(grasping, X_WO)
        runs = []
        for attempt in range(task.attempts):
            seed = place.run_seed + attempt
            t = time.perf_counter()
            result = grasping.run(
                num_touches=task.num_touches, max_time=task.max_time, seed=seed, X_WO=X_WO
            )
            runs.append(_run_record(result, seed, time.perf_counter() - t))
            if result.lifted:
                break
        first = runs[0]
        return dict(
            object=task.object,
            object_name=s.object.name,
            mass_kg=float(station.info.object_model.mass),
            placement=task.placement,
            xy=list(place.xy),
            yaw_deg=place.yaw_deg,
            close=task.close,
            rater=task.rater,
            top_only=task.top_only,
            min_tilt=task.min_tilt,
            priors=task.priors,
            descend_to_contact=task.descend_to_contact,
            robust_pool=task.robust_pool,
            footprint=task.footprint,
            pitch_fallback=task.pitch_fallback,
            near_rigid_threshold=task.near_rigid_threshold,
            hand_contact=task.hand_contact,
            num_touches=task.num_touches,
            build_s=build_s,
            lifted_within_2=any(r["lifted"] for r in runs[:2]) if task.attempts >= 2 else None,
            num_attempts=len(runs),
            **{k: v for k, v in first.items() if k != "seed"},
            attempts=runs,
        )
