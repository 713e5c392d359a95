"""Do the grasp labels mean what they should? Candidates executed with physics (S6 alone).

For one :class:`~vhdrake.experiments.tasks.LabelTask` the worker places the object on the
table of the main app's scenario (``grasp.yaml``) at a random placement
(:func:`~vhdrake.experiments.execution_worker.placement`), plans ``num_candidates`` grasp
candidates on the **true mesh** with the table (S4), labels each with its P(FC) on the true
mesh (the training label: ``force_closure_probabilities``, ``n_samples`` perturbations, the
table as an obstacle), keeps those the right arm reaches (IK of the trajectory's start pose
and of the grasp pose) and samples ``per_placement`` of them stratified by P(FC)
(:data:`PFC_BINS`, round robin over the bins in a seeded order), then executes the task's
``slot`` with :class:`~vhdrake.station.grasp_execution.GraspExecution`: start pose, pre-shape,
coordinated (or naive) close, lift 10 cm, hold 1 s, judged on the ground truth.

The plan of a placement is cached per worker, so sort tasks by (object, placement).
:func:`summarize` turns the records into the label-validity figures: ROC AUC of P(FC) for the
lift, the lift rate per P(FC) bin (calibration) and for P(FC) > 0.8, failure modes.

Used by ``apps/bench_label_validity.py`` through :func:`vhdrake.experiments.runner.run_tasks`
as ``"vhdrake.experiments.label_validity:LabelValidityWorker"``.
"""

from __future__ import annotations

import copy
from collections import Counter, OrderedDict

import numpy as np

from vhdrake import objects
from vhdrake.control.grasp_trajectory import COORDINATED_KEY_POINTS, NAIVE_KEY_POINTS
from vhdrake.experiments.execution_worker import placement, task_scenario
from vhdrake.experiments.tasks import LabelTask
from vhdrake.grasping.candidates import (
    PlannerParams,
    candidate_poses,
    candidate_preshapes,
    plan_candidates,
)
from vhdrake.grasping.hand import HandModel
from vhdrake.grasping.quality import force_closure_labels, force_closure_probabilities
from vhdrake.grasping.sdf import MeshSdf
from vhdrake.grasping.support import SupportPlane
from vhdrake.learning.metrics import roc_auc
from vhdrake.robot import armar6 as A
from vhdrake.station.grasp_execution import EXECUTION_FAILURES, GraspExecution
from vhdrake.station.scenario import SCENARIO_DIR, load_scenario

PFC_BINS = (0.0, 0.2, 0.5, 0.8, 1.0 + 1e-9)  # P(FC) strata: [0, .2), [.2, .5), [.5, .8), [.8, 1]
GOOD_PFC = 0.8  # "truly good" label
KEY_POINTS = {"coordinated": COORDINATED_KEY_POINTS, "naive": NAIVE_KEY_POINTS}
CACHE_SIZE = 2  # placements whose plan a worker keeps
# Perturbations of the executed candidates' second, low-noise estimate of the same label
# (``pfc_expected``): a 16-sample P(FC) has a standard error up to 0.125, which alone keeps
# its ROC AUC for the lift below that of the probability it estimates.
EXPECTED_SAMPLES = 256


def stratified_sample(pfc, reachable, per_placement: int, rng) -> list[int]:
    """Indices of up to ``per_placement`` reachable candidates, round robin over the
    :data:`PFC_BINS` strata (each stratum in a random order of ``rng``), so every label
    range is executed even where the planner offers few good or few bad grasps."""
    pfc = np.asarray(pfc, dtype=float)
    ok = np.flatnonzero(np.asarray(reachable, dtype=bool))
    strata = []
    for lo, hi in zip(PFC_BINS[:-1], PFC_BINS[1:], strict=True):
        members = ok[(pfc[ok] >= lo) & (pfc[ok] < hi)]
        strata.append(list(rng.permutation(members)))
    chosen: list[int] = []
    while len(chosen) < per_placement and any(strata):
        for stratum in strata:
            if stratum and len(chosen) < per_placement:
                chosen.append(int(stratum.pop(0)))
    return chosen


class LabelValidityWorker:
    """Plans, labels and samples one placement (cached), executes one candidate per task.

    A task's record: object, placement (xy, yaw), the candidate (index, planner, pre-shape, ε on the
    true mesh, its P(FC) label, ``pfc_expected`` (the same label with :data:`EXPECTED_SAMPLES`
    perturbations) and ``pfc_enveloping`` (the P(FC_env) variant, ``n_samples`` perturbations; both
    :meth:`relabel`), the hand links the unperturbed kinematic closing touches the true mesh with
    (``kinematic_contacts``), approach in W and its angle from straight down, deg), how many of the
    placement's candidates were reachable, and the execution
    (:class:`~vhdrake.station.grasp_execution.ExecutionResult` fields); ``candidate`` None when the
    placement had fewer sampled candidates than the slot."""

    def __init__(self):
        self._base = load_scenario(SCENARIO_DIR / "grasp.yaml")
        self._hand = HandModel()
        self._plans: OrderedDict[tuple, dict] = OrderedDict()
        self._executions: dict[tuple, GraspExecution] = {}
        self._sdf_cache: tuple = (None, None)  # (object model, its MeshSdf)

    def execution(self, task: LabelTask) -> GraspExecution:
        key = (task.object, task.close, task.max_motor_force, task.near_rigid_threshold)
        key += (task.hand_contact,)
        if key not in self._executions:
            self._executions.clear()  # one object at a time: tasks come sorted by object
            scenario = task_scenario(
                task.object, copy.deepcopy(self._base), task.near_rigid_threshold, task.hand_contact
            )
            if task.max_motor_force is not None:
                scenario.hand.max_motor_force = float(task.max_motor_force)
            self._executions[key] = GraspExecution(scenario, KEY_POINTS[task.close])
        return self._executions[key]

    def plan(self, task: LabelTask) -> dict:
        """The placement's pose, candidates, labels, reachability, arm start positions and
        sampled candidate indices (cached)."""
        key = (
            task.object,
            task.close,
            task.max_motor_force,
            task.near_rigid_threshold,
            task.hand_contact,
            task.placement,
            task.seed,
            task.per_placement,
            task.num_candidates,
            task.n_samples,
        )
        if key in self._plans:
            self._plans.move_to_end(key)
            return self._plans[key]
        ex = self.execution(task)
        info = ex.station.info
        place = placement(task.seed, task.placement, self._base.object.xy)
        top = ex.scenario.table.top_height
        X_WO = objects.resting_pose(
            info.object_model,
            x=place.xy[0],
            y=place.xy[1],
            z_surface=top,
            yaw=np.radians(place.yaw_deg),
        )
        mesh_W = info.object_model.mesh.copy()
        mesh_W.apply_transform(X_WO.GetAsMatrix4())
        rng = np.random.default_rng([task.seed, task.placement, 1])
        table = SupportPlane.table(top)
        cands = plan_candidates(
            mesh_W,
            PlannerParams(num_candidates=task.num_candidates),
            self._hand,
            rng,
            X_WO=X_WO.GetAsMatrix4(),
            support=table,
        )
        sdf = self._sdf(info.object_model)
        pfc = force_closure_probabilities(
            self._hand,
            sdf,
            candidate_poses(cands, "O"),
            task.n_samples,
            rng=rng,
            preshape=candidate_preshapes(cands),
            support=table.in_frame(X_WO.GetAsMatrix4()),
        )
        closed = self._hand.close(  # the unperturbed closing the labels perturb
            sdf,
            candidate_poses(cands, "O"),
            advance=True,
            max_travel=0.02,
            preshape=candidate_preshapes(cands),
            support=table.in_frame(X_WO.GetAsMatrix4()),
        )
        touching = [
            [closed.links[k] for k in np.flatnonzero(closed.mask[b] & closed.valid[b])]
            for b in range(len(cands))
        ]
        q_start = [ex.arm_positions(c.X_WT) for c in cands]
        reachable = [q is not None for q in q_start]
        sample = stratified_sample(pfc, reachable, task.per_placement, rng)
        plan = dict(
            touching=touching,
            place=place,
            X_WO=X_WO,
            candidates=cands,
            pfc=pfc,
            q_start=q_start,
            reachable=int(np.sum(reachable)),
            sample=sample,
        )
        self._plans[key] = plan
        while len(self._plans) > CACHE_SIZE:
            self._plans.popitem(last=False)
        return plan

    def relabel(
        self, task: LabelTask, plan: dict, i: int, n_samples: int, enveloping=False
    ) -> float:
        """P(FC) of candidate ``i`` again, with ``n_samples`` perturbations from its own
        generator (seeded by the task's seed and placement, ``i`` and the variant), and with
        ``enveloping`` the P(FC_env) variant
        (:func:`~vhdrake.grasping.quality.force_closure_labels`)."""
        ex = self.execution(task)
        info, top = ex.station.info, ex.scenario.table.top_height
        c = plan["candidates"][i]
        stream = 3 if enveloping else 2
        labels = force_closure_labels(
            self._hand,
            self._sdf(info.object_model),
            candidate_poses([c], "O"),
            n_samples,
            rng=np.random.default_rng([task.seed, task.placement, i, stream, n_samples]),
            preshape=candidate_preshapes([c]),
            support=SupportPlane.table(top).in_frame(plan["X_WO"].GetAsMatrix4()),
        )
        return float(labels[1 if enveloping else 0][0])

    def _sdf(self, model) -> MeshSdf:
        if self._sdf_cache[0] is not model:
            self._sdf_cache = (model, MeshSdf.from_mesh(model.mesh))
        return self._sdf_cache[1]

    def run(self, task: LabelTask | dict) -> dict:
        task = LabelTask.from_dict(task)
        plan = self.plan(task)
        place = plan["place"]
        record = dict(
            object=task.object,
            placement=task.placement,
            xy=list(place.xy),
            yaw_deg=place.yaw_deg,
            close=task.close,
            slot=task.slot,
            num_candidates=len(plan["candidates"]),
            reachable=plan["reachable"],
            candidate=None,
        )
        if task.slot >= len(plan["sample"]):
            return record
        i = plan["sample"][task.slot]
        c = plan["candidates"][i]
        approach = np.asarray(c.approach_W, dtype=float).reshape(3)
        record["candidate"] = dict(
            index=i,
            planner=c.planner,
            preshape=c.preshape,
            epsilon=float(c.epsilon),
            pfc=float(plan["pfc"][i]),
            kinematic_contacts=plan["touching"][i],
            approach_W=[float(x) for x in approach],
            from_down_deg=float(np.degrees(np.arccos(np.clip(-approach[2], -1.0, 1.0)))),
        )
        record["candidate"].update(
            pfc_expected=self.relabel(task, plan, i, EXPECTED_SAMPLES),
            pfc_enveloping=self.relabel(task, plan, i, task.n_samples, enveloping=True),
        )
        ex = self.execution(task)
        result = ex.run(
            c.X_WT,
            tuple(float(x) for x in c.preshape_tendon),
            X_WO=plan["X_WO"],
            q_arm=plan["q_start"][i],
        )
        record.update(result.to_dict())
        return record


def summarize(records: list[dict], good: float = GOOD_PFC) -> dict:
    """The label-validity figures of executed-candidate records (runner ``result`` dicts):
    count, ROC AUC of P(FC) for the lift, lift rate for P(FC) > ``good`` and ≤ ``good``,
    the calibration table (per :data:`PFC_BINS` stratum: candidates, mean P(FC), lift rate),
    the failure modes counted, and for the label variants ``expected_label``
    (``pfc_expected``) and ``enveloping_label`` (``pfc_enveloping``): AUC, lift rate above
    ``good``, count above ``good``, mean |difference| from P(FC) and calibration (None for
    records without the variant)."""
    rows = [r for r in records if r.get("candidate") is not None]
    pfc = np.array([r["candidate"]["pfc"] for r in rows], dtype=float)
    lifted = np.array([bool(r["lifted"]) for r in rows], dtype=bool)

    def rate(mask):
        return float(lifted[mask].mean()) if mask.any() else None

    def calibration(v):
        bins = []
        for lo, hi in zip(PFC_BINS[:-1], PFC_BINS[1:], strict=True):
            m = (v >= lo) & (v < hi)
            bins.append(
                dict(
                    range=[lo, min(hi, 1.0)],
                    candidates=int(m.sum()),
                    mean_pfc=float(v[m].mean()) if m.any() else None,
                    lift_rate=rate(m),
                )
            )
        return bins

    both = len(set(lifted.tolist())) == 2
    failures = Counter(r["failure"] for r in rows)

    def variant(field: str, samples: int | None):
        if not rows or not all(field in r["candidate"] for r in rows):
            return None
        v = np.array([r["candidate"][field] for r in rows], dtype=float)
        return dict(
            samples=samples,
            roc_auc=roc_auc(v, lifted) if both else None,
            lift_rate_good=rate(v > good),
            good_candidates=int((v > good).sum()),
            mean_abs_difference=float(np.mean(np.abs(v - pfc))),
            calibration=calibration(v),
        )

    return dict(
        candidates=len(rows),
        lifted=int(lifted.sum()),
        lift_rate=rate(np.ones(len(rows), bool)),
        roc_auc=roc_auc(pfc, lifted) if both else None,
        good_label=good,
        lift_rate_good=rate(pfc > good),
        lift_rate_not_good=rate(pfc <= good),
        good_candidates=int((pfc > good).sum()),
        calibration=calibration(pfc),
        failures={k: failures.get(k, 0) for k in EXECUTION_FAILURES},
        expected_label=variant("pfc_expected", EXPECTED_SAMPLES),
        enveloping_label=variant("pfc_enveloping", None),
        contacts=contact_agreement(
            [r["candidate"]["kinematic_contacts"] for r in rows if "contacts" in r],
            [r["contacts"] for r in rows if "contacts" in r],
            [bool(r["lifted"]) for r in rows if "contacts" in r],
        ),
    )


def _digit_links(links) -> set[str]:
    """Contact slot names with the palm's sample slots (``palm0`` …) as one ``"palm"``."""
    return {"palm" if name.startswith("palm") else name for name in links}


_FINGERS = tuple(name.lower() for name in A.FINGER_NAMES)  # the slot names' digit part


def _has_thumb(links: set[str]) -> bool:
    return any(n.startswith("thumb") for n in links)


def _opposed(links: set[str]) -> bool:
    """Whether a contact set opposes a finger with the thumb or the palm."""
    finger = any(n[:-1] in _FINGERS for n in links)
    return finger and ("palm" in links or _has_thumb(links))


def contact_agreement(kinematic, physical, lifted) -> dict | None:
    """Do the planning hand's contacts (the label's unperturbed kinematic closing) happen
    in physics? ``kinematic``: per execution the slot names that closing touches with;
    ``physical``: per execution the links touching the object when the simulated hand is
    closed at the grasp pose (``ExecutionResult.contacts``); ``lifted``: per execution.
    Returns the mean Jaccard index of the two link sets (over all executions and over those
    where the simulated hand touches at all), how often it touches nothing, how often the
    thumb contact agrees, per link the fraction of executions touching kinematically,
    physically and both, and how often each closing opposes a finger with the thumb or the
    palm (with the lift rate when physics does and when it does not); None without
    executions."""
    kin = [_digit_links(k) for k in kinematic]
    phys = [_digit_links(p) for p in physical]
    lifted = np.asarray(lifted, dtype=bool)
    n = len(kin)
    if n == 0:
        return None
    jaccard = [len(k & p) / len(k | p) if k | p else 1.0 for k, p in zip(kin, phys, strict=True)]
    thumb = ([_has_thumb(k) for k in kin], [_has_thumb(p) for p in phys])
    touching = [j for j, p in zip(jaccard, phys, strict=True) if p]
    names = sorted(set().union(*kin, *phys))
    links = {
        name: dict(
            kinematic=sum(name in k for k in kin) / n,
            physical=sum(name in p for p in phys) / n,
            both=sum(name in k and name in p for k, p in zip(kin, phys, strict=True)) / n,
        )
        for name in names
    }
    opposed = np.array([_opposed(p) for p in phys], dtype=bool)
    return dict(
        executions=n,
        mean_jaccard=float(np.mean(jaccard)),
        untouched=1.0 - len(touching) / n,
        mean_jaccard_touching=float(np.mean(touching)) if touching else None,
        thumb_agreement=float(np.mean(np.equal(*thumb))),
        thumb_kinematic=float(np.mean(thumb[0])),
        thumb_physical=float(np.mean(thumb[1])),
        opposed_kinematic=float(np.mean([_opposed(k) for k in kin])),
        opposed_physical=float(opposed.mean()),
        lift_rate_opposed=float(lifted[opposed].mean()) if opposed.any() else None,
        lift_rate_not_opposed=float(lifted[~opposed].mean()) if (~opposed).any() else None,
        links=links,
    )
