"""Benchmark: the conventional grasping baseline of Fig 4.6 (§4.4.1) on the 12 test objects.

Each test object (``objects.TEST_SET_YCB``) rests on the table in 5 random orientations; the
station's head camera sees it (S1, ~100 points with normals), the next-best-touch planner
touches its unseen back once (S2, executed geometrically), a GPIS fuses both and 800 grasp
candidates are planned on its mesh (surface- and skeleton-based planners). For every candidate
we record the planner's ε on the estimate and the true P(FC) on the ground-truth mesh (16 pose
perturbations, Weisz & Allen). Reported per object:

* success rate of the baseline: precision of "ε > threshold" (default 0: force closure on the
  estimate) against "P(FC) > 0.8" (§4.4.1) — the thesis's baseline fails on about 35 %;
* top-1 success: the share of scenes whose highest-ε candidate has P(FC) > 0.8;
* the fraction of candidates that are truly good (P(FC) > 0.8);
* the same three against P(FC_env) > 0.8, the label variant that also needs the palm or a
  proximal or medial segment to touch (computed from the same closings): the executions of
  ``apps/bench_label_validity.py`` lift far more often where it is high;
* label throughput: P(FC) labels (n_samples = 16) per second per core (wall clock of a
  single-threaded worker, and per CPU second, which other load on the core does not lower).

Runs on Ray actors via ``vhdrake.experiments.runner`` (``--workers``; 0 = in-process), one
:class:`~vhdrake.experiments.tasks.CandidateTask` per scene; per-scene records go to
``<json>.jsonl`` as they finish (``--resume`` continues an interrupted run).
``--quick``: 1 orientation and 200 candidates per object; ``--inputs standin`` replaces S1/S2 by
the fast geometric stand-ins of ``vhdrake.station.grasp_scene``. ``--priors``: S2 and the
GPIS use the scene priors of ``apps/bench_fusion.py --priors`` (not in the thesis: the estimate
cut at the table, contacts on it under the seen footprint, the camera's free space, thin-plate
R ≥ 0.3 m; ``vhdrake.station.grasp_scene.prior_gpis`` / ``free_space_evidence``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from vhdrake import objects
from vhdrake.core import cli
from vhdrake.experiments.candidate_worker import planner_params
from vhdrake.experiments.runner import run_tasks, task_key
from vhdrake.experiments.tasks import CandidateTask

THRESHOLD_PFC = 0.8  # §4.4.1
THESIS_BASELINE_FAILURE = 0.35  # §4.4.2: "the baseline fails in 35 % of the cases"


INPUTS = {
    "station": "S1: the station's head camera renders the object, the extractor keeps ~100 "
    "points with normals; S2: 1 touch on the unseen back chosen by the next-best-touch "
    "planner (IGEF) and executed geometrically (vhdrake.station.grasp_scene.sense_scene)",
    "standin": "~100 visual points (visible side of the ground-truth mesh, 1 mm noise) + 1 "
    "touch on the back (geometric stand-ins, vhdrake.station.grasp_scene.make_scene)",
}


def summarise(records: list[dict], eps_threshold: float) -> dict:
    per_object: dict[str, dict] = {}
    by_obj: dict[str, list[dict]] = {}
    for r in records:
        if "result" in r:
            by_obj.setdefault(r["result"]["object"], []).append(r["result"])
    all_sel = all_good = all_n = 0
    all_tp = 0
    top_hits = top_n = 0
    labels = label_time = cpu_labels = cpu_time = 0.0
    for name, scenes in sorted(by_obj.items()):
        eps = np.concatenate([np.asarray(s["epsilon"], float) for s in scenes])
        pfc = np.concatenate([np.asarray(s["pfc"], float) for s in scenes])
        planner = np.concatenate([np.asarray(s["planner"]) for s in scenes])
        good = pfc > THRESHOLD_PFC
        sel = eps > eps_threshold
        tops = _top1_hits(scenes, "pfc", eps_threshold)
        n_labels = sum(s["num_candidates"] for s in scenes)
        t_labels = sum(s["time_labels_s"] for s in scenes)
        cpu = [s for s in scenes if "cpu_labels_s" in s]
        c_labels = sum(s["cpu_labels_s"] for s in cpu)
        n_cpu = sum(s["num_candidates"] for s in cpu)
        env = _env_rates(scenes, sel, eps_threshold)
        per_object[name] = dict(
            scenes=len(scenes),
            candidates=int(len(pfc)),
            selected=int(sel.sum()),
            success_rate=float(np.mean(good[sel])) if sel.any() else None,
            top1_success=float(np.mean(tops)) if tops else None,
            fraction_truly_good=float(np.mean(good)) if len(good) else None,
            fraction_truly_good_surface=_frac(good[planner == "surface"]),
            fraction_truly_good_skeleton=_frac(good[planner == "skeleton"]),
            mean_pfc=float(np.mean(pfc)) if len(pfc) else None,
            **env,
            labels_per_s_per_core=n_labels / t_labels if t_labels > 0 else None,
            labels_per_cpu_s=n_cpu / c_labels if c_labels > 0 else None,
            plan_s_per_scene=float(np.mean([s["time_plan_s"] for s in scenes])),
        )
        all_sel += int(sel.sum())
        all_tp += int((good & sel).sum())
        all_good += int(good.sum())
        all_n += len(good)
        top_hits += sum(tops)
        top_n += len(tops)
        labels += n_labels
        label_time += t_labels
        cpu_labels += n_cpu
        cpu_time += c_labels

    def mean_of(key):
        vals = [v[key] for v in per_object.values() if v[key] is not None]
        return float(np.mean(vals)) if vals else None

    overall = dict(
        # Mean of the per-object rates (each object weighs the same, as in Fig 4.7) ...
        success_rate=mean_of("success_rate"),
        top1_success=mean_of("top1_success"),
        fraction_truly_good=mean_of("fraction_truly_good"),
        # The same against P(FC_env) > 0.8 (the label variant that needs an enveloping contact)
        success_rate_env=mean_of("success_rate_env"),
        top1_success_env=mean_of("top1_success_env"),
        fraction_truly_good_env=mean_of("fraction_truly_good_env"),
        # ... and pooled over all candidates (objects with many selected candidates dominate).
        success_rate_pooled=all_tp / all_sel if all_sel else None,
        top1_success_pooled=top_hits / top_n if top_n else None,
        fraction_truly_good_pooled=all_good / all_n if all_n else None,
        labels_per_s_per_core=labels / label_time if label_time else None,
        labels_per_cpu_s=cpu_labels / cpu_time if cpu_time else None,
        candidates=all_n,
        selected=all_sel,
        scenes=sum(len(v) for v in by_obj.values()),
        compute_s=float(
            sum(
                s["time_scene_s"] + s["time_gpis_s"] + s["time_plan_s"] + s["time_labels_s"]
                for v in by_obj.values()
                for s in v
            )
        ),
    )
    return dict(per_object=per_object, overall=overall)


def _top1_hits(scenes: list[dict], label: str, eps_threshold: float) -> list[bool]:
    """Per scene with a candidate above ``eps_threshold``: whether its highest-ε candidate has
    ``label`` (``"pfc"`` or ``"pfc_env"``) > 0.8."""
    return [
        float(np.asarray(s[label])[int(np.argmax(s["epsilon"]))]) > THRESHOLD_PFC
        for s in scenes
        if s["num_candidates"] and max(s["epsilon"]) > eps_threshold
    ]


def _env_rates(scenes: list[dict], sel: np.ndarray, eps_threshold: float) -> dict:
    """Success of the selected (``sel``), top-1 success and the truly good fraction against
    P(FC_env) > 0.8; None each where a scene has no ``pfc_env`` (records of older runs)."""
    keys = ("success_rate_env", "top1_success_env", "fraction_truly_good_env")
    if not all("pfc_env" in s for s in scenes):
        return dict.fromkeys(keys)
    good = np.concatenate([np.asarray(s["pfc_env"], float) for s in scenes]) > THRESHOLD_PFC
    tops = _top1_hits(scenes, "pfc_env", eps_threshold)
    return dict(zip(keys, (_frac(good[sel]), _frac(np.asarray(tops)), _frac(good)), strict=True))


def _frac(x: np.ndarray):
    return float(np.mean(x)) if len(x) else None


def _fmt(v, pct=True):
    if v is None:
        return "—"
    return f"{100 * v:.0f} %" if pct else f"{v:.0f}"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--json",
        type=cli.output_file(make_parents=True),
        required=True,
        help="where to write the summary",
    )
    parser.add_argument("--quick", action="store_true", help="1 orientation, 200 candidates")
    parser.add_argument(
        "--objects",
        nargs="*",
        default=None,
        help="library names, mesh files or the sets test / training / primitives (default: test)",
    )
    parser.add_argument("--orientations", type=int, default=None, help="default 5 (quick: 1)")
    parser.add_argument("--num_candidates", type=int, default=None, help="default 800 (200)")
    parser.add_argument(
        "--n_samples", type=cli.positive_int, default=16, help="perturbations per label"
    )
    parser.add_argument(
        "--eps_threshold", type=cli.finite_float, default=0.0, help="baseline ε threshold"
    )
    parser.add_argument(
        "--workers", type=cli.nonnegative_int, default=2, help="Ray actors (0: in-process)"
    )
    parser.add_argument("--seed", type=cli.nonnegative_int, default=0)
    parser.add_argument("--resume", action="store_true", help="continue <json>.jsonl")
    parser.add_argument(
        "--inputs",
        choices=("station", "standin"),
        default="station",
        help="S1/S2 from the station camera and the next-best-touch planner, or the fast "
        "geometric stand-ins",
    )
    parser.add_argument(
        "--plan_on",
        choices=("estimate", "ground_truth"),
        default="estimate",
        help="plan on the GPIS estimate (the baseline) or on the true mesh (a control)",
    )
    parser.add_argument(
        "--table",
        choices=("on", "off"),
        default="on",
        help="plan and label with the table top as an obstacle for the hand (off: as before)",
    )
    parser.add_argument(
        "--priors",
        action="store_true",
        help="S2 and the GPIS with the scene priors of bench_fusion --priors (not in the thesis)",
    )
    parser.add_argument(
        "--planner_params",
        type=json.loads,
        default=None,
        help="PlannerParams overrides as JSON, e.g. '{\"aim_offsets\": [[0.05, 0]]}'",
    )
    cli.add_standard_arguments(parser, objects, keywords=tuple(objects.OBJECT_SETS))
    args = parser.parse_args(argv)

    try:
        names = objects.resolve_object_names(args.objects or ["test"])
    except (ValueError, FileNotFoundError) as err:
        parser.error(f"--objects: {err}")
    for flag in ("orientations", "num_candidates"):
        value = getattr(args, flag)
        if value is not None and value < 1:
            parser.error(f"--{flag}: expected an integer ≥ 1, got {value}")
    n_orient = args.orientations if args.orientations is not None else (1 if args.quick else 5)
    n_cand = (
        args.num_candidates if args.num_candidates is not None else (200 if args.quick else 800)
    )
    try:
        tasks = [
            CandidateTask(
                object=n,
                orientation=k,
                seed=args.seed,
                num_candidates=n_cand,
                n_samples=args.n_samples,
                inputs=args.inputs,
                plan_on=args.plan_on,
                table=args.table == "on",
                planner=args.planner_params,
                priors=args.priors,
            )
            for n in names
            for k in range(n_orient)
        ]
    except ValueError as err:
        parser.error(str(err))
    try:  # the overrides' values too, before any scene is sensed
        planner_params(tasks[0])
    except (TypeError, ValueError) as err:
        parser.error(f"--planner_params: {err}")
    jsonl = args.json.with_suffix(".jsonl")
    cli.check_resume(parser, jsonl, tasks, resume=args.resume)
    t = time.perf_counter()
    records = run_tasks(
        tasks,
        "vhdrake.experiments.candidate_worker:CandidateBenchWorker",
        jsonl,
        num_workers=args.workers,
        resume=args.resume,
        desc="scenes",
    )
    wall = time.perf_counter() - t
    keys = {task_key(t) for t in tasks}
    records = [r for r in records if r["key"] in keys]
    errors = [dict(task=r["task"], error=r["error"]) for r in records if "error" in r]
    summary = summarise(records, args.eps_threshold)
    out = dict(
        config=dict(
            objects=names,
            orientations=n_orient,
            num_candidates=n_cand,
            n_samples=args.n_samples,
            eps_threshold=args.eps_threshold,
            pfc_threshold=THRESHOLD_PFC,
            workers=args.workers,
            seed=args.seed,
            quick=args.quick,
            resumed=args.resume,
            plan_on=args.plan_on,
            table=args.table,
            planner_params=args.planner_params,
            priors=args.priors,
            wall_s=wall,
            inputs=INPUTS[args.inputs],
        ),
        thesis_baseline_success_rate=1 - THESIS_BASELINE_FAILURE,
        errors=errors,
        **summary,
    )
    args.json.parent.mkdir(parents=True, exist_ok=True)
    cli.write_text_atomic(args.json, json.dumps(out, indent=1))
    print(
        "| object | scenes | success (ε>thr, P(FC)>0.8) | top-1 | truly good "
        "| against P(FC_env) > 0.8: success, top-1, truly good "
        "| labels/s/core (wall; per CPU-s) |"
    )
    print("|---|---|---|---|---|---|---|")
    rows = [(name, r, r["selected"], "") for name, r in summary["per_object"].items()]
    o = summary["overall"]
    pooled = f"pooled {_fmt(o['success_rate_pooled'])}, "
    rows.append(("**mean of objects**", o, o["selected"], pooled))
    for name, r, selected, extra in rows:
        env = ", ".join(
            _fmt(r[k]) for k in ("success_rate_env", "top1_success_env", "fraction_truly_good_env")
        )
        print(
            f"| {name} | {r['scenes']} | {_fmt(r['success_rate'])} ({extra}{selected} sel.) | "
            f"{_fmt(r['top1_success'])} | {_fmt(r['fraction_truly_good'])} | {env} | "
            f"{_fmt(r['labels_per_s_per_core'], pct=False)}; "
            f"{_fmt(r['labels_per_cpu_s'], pct=False)} |"
        )
    if errors:
        print(f"{len(errors)} scenes failed; see {args.json}")
    print(f"wrote {args.json} ({wall:.0f} s)")


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
