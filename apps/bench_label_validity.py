"""Benchmark: do the P(FC) labels predict a physical lift? (label validity, S6 alone)

Each object rests at ``--placements`` random placements on the table of the main app's
scenario (``grasp.yaml``; xy within ±3 cm, yaw uniform, seeded by ``--seed``). Per placement,
200 grasp candidates are planned on the true mesh with the table (S4) and labelled with the
training label, P(FC) on the true mesh (16 perturbations, 5 mm / 0.05 rad, μ = 0.5, the table
as an obstacle); of those the right arm reaches, ``--per_placement`` are sampled stratified by
P(FC) ([0, .2), [.2, .5), [.5, .8), [.8, 1], round robin) and each is executed with physics
in Drake: the arm set at the grasp trajectory's start pose, the candidate's pre-shape, the
coordinated close (``--close naive`` for the ablation), a 10 cm lift and a 1 s hold, judged on
the ground truth (lowest point ≥ 5 cm above the table, held). No perception and no transit:
this measures the labels and the closing, not the estimate
(``vhdrake.experiments.label_validity``, ``vhdrake.station.grasp_execution``).

Reported: ROC AUC of P(FC) for the lift, the lift rate of P(FC) > 0.8 and ≤ 0.8 grasps, the
calibration (lift rate per P(FC) stratum, also as a PNG beside the JSON), failure modes (pushed
before the close, toppled, slipped, not grasped), per object and for all; top grasps (approach
within 60° of straight down, the ones the robot executes) separately. Two label variants of each
executed candidate are measured beside P(FC): the same label with 256 perturbations (its AUC
separates what the label model gets wrong from the 16-sample noise) and P(FC_env), force closure
with a contact on the palm or a proximal or medial segment (``vhdrake.grasping.quality``).

Runs on Ray actors (``--workers``; 0 = in-process), one task per executed candidate; records
go to ``<json>.jsonl`` as they finish (``--resume`` continues an interrupted run of the same
arguments). Default: the 8 robot-validation objects × 5 placements × 8 candidates (320);
``--quick``: 2 objects × 1 placement × 4.

Example: ``python apps/bench_label_validity.py --json results/bench_label_validity.json``
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from vhdrake import objects
from vhdrake.core import cli
from vhdrake.experiments.execution_worker import (
    GRASP_OBJECT_GROUPS,
    GRASP_OBJECT_KEYWORDS,
    resolve_grasp_objects,
)
from vhdrake.experiments.label_validity import summarize
from vhdrake.experiments.runner import in_task_order, run_tasks
from vhdrake.experiments.tasks import EXECUTION_CLOSE, LabelTask, add_contact_model_arguments

QUICK_OBJECTS = ("multimeter", "spray_bottle")
TOP_ANGLE = 60.0  # deg: "top grasp" = approach within this angle of straight down
APPROACH_BINS = (0.0, 10.0, 30.0, 60.0, 180.0)  # deg from straight down: the by_approach rows


def report(results: list[dict], names: list[str]) -> dict:
    """All, top grasps only, per approach angle (:data:`APPROACH_BINS`, deg from straight
    down; keys "lo-hi") and per-object label-validity figures (:func:`summarize`)."""
    executed = [r for r in results if r.get("candidate") is not None]
    top = [r for r in executed if r["candidate"]["from_down_deg"] <= TOP_ANGLE]
    by_approach = {}
    for lo, hi in zip(APPROACH_BINS[:-1], APPROACH_BINS[1:], strict=True):
        rows = [r for r in executed if lo <= r["candidate"]["from_down_deg"] < hi]
        by_approach[f"{lo:.0f}-{hi:.0f}"] = summarize(rows)
    return dict(
        all=summarize(executed),
        top_grasps=summarize(top),
        by_approach=by_approach,
        per_object={n: summarize([r for r in executed if r["object"] == n]) for n in names},
    )


def plot_calibration(summary: dict, path) -> None:
    """Lift rate against the mean label of each stratum as a PNG: P(FC) of all and of the top
    grasps, and P(FC_env) of all when the records have it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.5, 4.2), dpi=120)
    ax.plot([0, 1], [0, 1], color="0.7", lw=1, ls="--", label="calibrated")
    env = summary["all"]["enveloping_label"]
    curves = [("all", summary["all"], "o-"), ("top grasps", summary["top_grasps"], "s--")]
    if env is not None:
        curves.append(("all, P(FC_env)", dict(env, candidates=summary["all"]["candidates"]), "^:"))
    for name, s, style in curves:
        bins = [b for b in s["calibration"] if b["candidates"]]
        if bins:
            auc = s["roc_auc"]
            label = f"{name} (n={s['candidates']}"
            label += f", AUC {auc:.2f})" if auc is not None else ")"
            ax.plot(
                [b["mean_pfc"] for b in bins], [b["lift_rate"] for b in bins], style, label=label
            )
            for b in bins:
                ax.annotate(
                    str(b["candidates"]),
                    (b["mean_pfc"], b["lift_rate"]),
                    fontsize=7,
                    xytext=(3, 3),
                    textcoords="offset points",
                )
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("label: P(FC) or P(FC_env) (mean of the stratum)")
    ax.set_ylabel("lifted with physics (fraction)")
    ax.set_title("Label validity: labels vs executed lift")
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _pct(v) -> str:
    return "—" if v is None else f"{100 * v:.0f} %"


def print_table(out: dict) -> None:
    print("| objects | executed | lifted | AUC | lifted, P(FC) > 0.8 | lifted, ≤ 0.8 | failures |")
    print("|---|---|---|---|---|---|---|")
    rows = [("all", out["all"]), ("top grasps", out["top_grasps"])]
    rows += list(out["per_object"].items())
    for name, s in rows:
        fails = ", ".join(f"{k} {v}" for k, v in s["failures"].items() if v and k != "none")
        print(
            f"| {name} | {s['candidates']} | {_pct(s['lift_rate'])} | {_decimal(s['roc_auc'])} | "
            f"{_pct(s['lift_rate_good'])} of {s['good_candidates']} | "
            f"{_pct(s['lift_rate_not_good'])} | {fails or '—'} |"
        )
    print()
    print("| objects | label | AUC | lifted, label > 0.8 |")
    print("|---|---|---|---|")
    for name, s in rows[:2]:
        print(
            f"| {name} | P(FC), 16 samples | {_decimal(s['roc_auc'])} | "
            f"{_pct(s['lift_rate_good'])} of {s['good_candidates']} |"
        )
        for key, label in (
            ("expected_label", "P(FC), 256 samples"),
            ("enveloping_label", "P(FC_env), 16 samples"),
        ):
            e = s[key]
            if e is not None:
                print(
                    f"| {name} | {label} | {_decimal(e['roc_auc'])} | "
                    f"{_pct(e['lift_rate_good'])} of {e['good_candidates']} |"
                )
    print()
    print("| approach from straight down | executed | lifted | lifted, P(FC) > 0.8 |")
    print("|---|---|---|---|")
    for name, s in out["by_approach"].items():
        print(
            f"| {name}° | {s['candidates']} | {_pct(s['lift_rate'])} | "
            f"{_pct(s['lift_rate_good'])} of {s['good_candidates']} |"
        )
    c = out["all"]["contacts"]
    if c is not None:
        print()
        print(
            f"Kinematic vs simulated hand, {c['executions']} executions: the simulated hand "
            f"touches nothing in {_pct(c['untouched'])}; link sets' mean Jaccard "
            f"{c['mean_jaccard']:.2f} ({_decimal(c['mean_jaccard_touching'])} where it touches); "
            f"thumb touches {_pct(c['thumb_kinematic'])} kinematic, "
            f"{_pct(c['thumb_physical'])} simulated (agree {_pct(c['thumb_agreement'])}); "
            f"finger opposed by thumb or palm {_pct(c['opposed_kinematic'])} kinematic, "
            f"{_pct(c['opposed_physical'])} simulated (lifted {_pct(c['lift_rate_opposed'])} "
            f"of those, {_pct(c['lift_rate_not_opposed'])} of the others)"
        )


def _decimal(v) -> str:
    return "—" if v is None else f"{v:.2f}"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--json", type=cli.output_file(".json", make_parents=True), required=True)
    p.add_argument("--quick", action="store_true", help="2 objects × 1 placement × 4 grasps")
    p.add_argument(
        "--objects", nargs="+", default=None, help="labels, sets, library names or mesh files"
    )
    p.add_argument("--placements", type=cli.positive_int, default=None, help="per object (5)")
    p.add_argument("--per_placement", type=cli.positive_int, default=None, help="grasps (8)")
    p.add_argument("--close", choices=EXECUTION_CLOSE, default="coordinated")
    p.add_argument(
        "--max_motor_force", type=cli.positive_float, default=None, help="N per hand motor"
    )
    add_contact_model_arguments(p)
    p.add_argument("--workers", type=cli.nonnegative_int, default=1, help="Ray actors")
    p.add_argument("--seed", type=cli.nonnegative_int, default=0, help="placements, planner")
    p.add_argument("--resume", action="store_true", help="continue <json>.jsonl")
    p.add_argument("--no_progress", action="store_true")
    cli.add_debug_argument(p)
    cli.add_standard_arguments(p, objects, GRASP_OBJECT_GROUPS, keywords=GRASP_OBJECT_KEYWORDS)
    args = p.parse_args(argv)
    try:
        names = resolve_grasp_objects(
            args.objects or list(QUICK_OBJECTS if args.quick else objects.ROBOT_VALIDATION_SET)
        )
    except ValueError as err:
        p.error(f"--objects: {err}")
    placements = args.placements or (1 if args.quick else 5)
    per = args.per_placement or (4 if args.quick else 8)
    tasks = [
        LabelTask(
            object=n,
            placement=k,
            seed=args.seed,
            slot=j,
            per_placement=per,
            close=args.close,
            max_motor_force=args.max_motor_force,
            near_rigid_threshold=args.near_rigid_threshold,
            hand_contact=args.hand_contact,
        )
        for n in names
        for k in range(placements)
        for j in range(per)
    ]
    jsonl = args.json.with_suffix(".jsonl")
    cli.check_resume(p, jsonl, tasks, resume=args.resume)
    t = time.perf_counter()
    records = run_tasks(
        tasks,
        "vhdrake.experiments.label_validity:LabelValidityWorker",
        jsonl,
        num_workers=args.workers,
        resume=args.resume,
        desc="grasps",
        progress=not args.no_progress,
    )
    wall = time.perf_counter() - t
    results, errors = in_task_order(records, tasks)
    summary = report(results, names)
    executed = [r for r in results if r.get("candidate") is not None]
    out = dict(
        config=dict(
            objects=names,
            placements=placements,
            per_placement=per,
            close=args.close,
            max_motor_force=args.max_motor_force,
            near_rigid_threshold=args.near_rigid_threshold,
            hand_contact=args.hand_contact,
            seed=args.seed,
            workers=args.workers,
            quick=args.quick,
            resumed=args.resume,
            wall_s=wall,
            sim_s_per_grasp=float(np.mean([r["sim_time"] for r in executed])) if executed else None,
            wall_s_per_grasp=float(np.mean([r["wall_s"] for r in executed])) if executed else None,
        ),
        errors=errors,
        **summary,
        records=results,
    )
    cli.write_text_atomic(args.json, json.dumps(out, indent=1))
    png = args.json.with_suffix(".png")
    plot_calibration(summary, png)
    print_table(summary)
    if errors:
        print(f"{len(errors)} of {len(tasks)} tasks failed; see {args.json}", file=sys.stderr)
    print(f"wrote {args.json} and {png} ({wall:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
