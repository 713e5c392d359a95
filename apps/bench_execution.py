"""Benchmark: grasp execution with the whole visuo-haptic pipeline on the station (§4.5.6).

Each object rests on the table of the default scenario at ``--placements`` random placements
(xy uniform within ±3 cm of the scenario's object xy, yaw uniform; seeded by ``--seed`` and
the placement index, so every variant sees the same placements and seeds). For each placement
the station runs S1–S6 (head camera, ``--touches`` touches, GPIS, 500 candidates, rating,
grasp, lift, hold; ``vhdrake.station.grasp_pipeline.StationGrasping``). The grasp is judged on
the ground truth (``lifted``: the object ≥ 5 cm above the table, held by the hand) and by the
supervisor from its own sensors, the wrist F/T and the hand's tendon closures (``verdict``:
held / dropped / failed; ``GraspSupervisorParams.hold_verdict``). As in Table 4.6
("with up to 2 attempts") a placement not lifted is run once more from a fresh context with
the next seed (the simulator puts the object back); ``--quick`` makes 1 attempt.

Reported per object: lift success on the first attempt and within 2 attempts, how often the
F/T verdict agrees with the ground truth, the real robot's row of thesis Table 4.6 beside it
(robot-validation objects; on the robot the rating was the learned metric, here ε or P(FC) on
the estimate) and the success of each variant; the mean of objects; simulated and wall time
per mode (s, mean per run).

Ablations (each adds variants, run on the same placements): ``--close`` the coordinated
closing of §4.5.4 or the naive one (close, then lift), ``--rater`` the ε baseline, P(FC) on
the estimate (``robust``), its P(FC_env) variant (``robust_env``), the shipped network
(``learned``) or its P(FC_env) head (``learned_env``), both labels ranked by
``grasping.rating.envelope_first`` (``robust_env_first``, ``learned_env_first``: high P(FC_env)
first, then P(FC)), or as a diagnostic the label itself on the true mesh (``oracle``: P(FC),
``oracle_env``: P(FC_env), ``oracle_env_first``; what a perfect learned metric would choose, an
upper bound of better rating), ``--touches_ablation``
0 touches (vision only) beside ``--touches``. Options that change every run: ``--priors`` (the
scene priors in S2 and the GPIS), ``--descend_to_contact`` (descend through the grasp pose
until the wrist F/T feels contact and grasp there), ``--robust_pool`` (S4 keeps the most
robust of that many times the candidates), ``--footprint`` (S4 also plans footprint grasps
and tries them first), ``--pitch_fallback`` (half or no wrist pitch where the pitched start
is out of reach), ``--min_tilt``, ``--any_approach``.

Runs on Ray actors via ``vhdrake.experiments.runner`` (``--workers``; 0 = in-process), one
:class:`~vhdrake.experiments.tasks.ExecutionTask` per placement and variant; records go to
``<json>.jsonl`` as they finish (``--resume`` continues an interrupted run). ``--quick``: the
8 robot-validation objects, 1 placement, the default variant, 1 attempt.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from vhdrake import objects
from vhdrake.core import cli
from vhdrake.experiments.execution_worker import (
    GRASP_OBJECT_GROUPS,
    GRASP_OBJECT_KEYWORDS,
    resolve_grasp_objects,
)
from vhdrake.experiments.runner import in_task_order, run_tasks
from vhdrake.experiments.tasks import (
    EXECUTION_RATERS,
    ExecutionTask,
    add_contact_model_arguments,
)
from vhdrake.learning.rater import rater_by_name

# Thesis Table 4.6: validation on the real ARMAR-6 (Ottenhaus et al. 2019): mass, lifted,
# attempts needed (of at most 2).
THESIS_TABLE_4_6 = {
    "aluminum_profile": dict(mass_kg=1.2, lifted=True, attempts=2),
    "hammer": dict(mass_kg=0.8, lifted=True, attempts=2),
    "multimeter": dict(mass_kg=0.4, lifted=True, attempts=1),
    "screw_box": dict(mass_kg=0.4, lifted=True, attempts=2),
    "power_drill": dict(mass_kg=0.9, lifted=True, attempts=2),
    "cutter": dict(mass_kg=0.3, lifted=True, attempts=2),
    "pliers": dict(mass_kg=0.3, lifted=True, attempts=1),
    "spray_bottle": dict(mass_kg=0.2, lifted=True, attempts=1),
}
MODES = ("look", "touch", "fuse", "plan", "rate", "filter", "approach", "descend", "grasp")
MODES += ("lift", "hold", "done")
RATERS = EXECUTION_RATERS  # "both": the first two, "all": all
CLOSINGS = ("coordinated", "naive")
DEFAULT_PLACEMENTS = 5


def variant_name(close: str, rater: str, num_touches: int) -> str:
    """Name of a variant, e.g. ``coordinated/epsilon/1 touch``."""
    return f"{close}/{rater}/{num_touches} touch{'' if num_touches == 1 else 'es'}"


def _mean(values):
    values = [float(v) for v in values if v is not None]
    return float(np.mean(values)) if values else None


def _rates(results: list[dict]) -> dict:
    return dict(
        placements=len(results),
        lift_first=_mean([r["lifted"] for r in results]),
        lift_within_2=_mean([r.get("lifted_within_2") for r in results]),
    )


def _failures(runs: list[dict]) -> dict[str, int]:
    """How many ``runs`` ended in each failure mode (``grasp_pipeline.failure_mode``; runs
    recorded before it existed count as "unknown")."""
    out: dict[str, int] = {}
    for a in runs:
        mode = a.get("failure", "unknown")
        if mode != "none":
            out[mode] = out.get(mode, 0) + 1
    return dict(sorted(out.items()))


def summarise(results: list[dict], reference: str) -> dict:
    """Per-object and mean-of-objects figures of the runs' ``results`` (see the module docstring).

    ``reference``: the variant (:func:`variant_name`) whose success is an object's headline;
    every variant's success is listed under ``variants``. The F/T agreement counts every run
    (all attempts, all variants): the verdict "held" agrees with a lift, "dropped" and
    "failed" with no lift. Timings: mean simulated and wall seconds per mode per run."""
    by_obj: dict[str, list[dict]] = {}
    for r in results:
        by_obj.setdefault(r["object"], []).append(r)
    per_object: dict[str, dict] = {}
    runs_all: list[dict] = []
    for name, placed in by_obj.items():
        variants: dict[str, list[dict]] = {}
        for r in placed:
            key = variant_name(r["close"], r["rater"], r["num_touches"])
            variants.setdefault(key, []).append(r)
        runs = [a for r in placed for a in r.get("attempts") or [r]]
        runs_all += runs
        agree = [(a["verdict"] == "held") == bool(a["lifted"]) for a in runs]
        head = variants.get(reference, [])
        per_object[name] = dict(
            mass_kg=placed[0].get("mass_kg"),
            **_rates(head),
            ft_agreement=_mean(agree),
            ft_held_not_lifted=sum(a["verdict"] == "held" and not a["lifted"] for a in runs),
            ft_lifted_not_held=sum(a["verdict"] != "held" and a["lifted"] for a in runs),
            runs=len(runs),
            failures=_failures(runs),
            thesis_table_4_6=THESIS_TABLE_4_6.get(name),
            variants={k: _rates(v) for k, v in sorted(variants.items())},
        )
    names = sorted({v for o in per_object.values() for v in o["variants"]})
    overall = dict(
        objects=len(per_object),
        lift_first=_mean([o["lift_first"] for o in per_object.values()]),
        lift_within_2=_mean([o["lift_within_2"] for o in per_object.values()]),
        ft_agreement=_mean([o["ft_agreement"] for o in per_object.values()]),
        ft_agreement_pooled=_mean(
            [(a["verdict"] == "held") == bool(a["lifted"]) for a in runs_all]
        ),
        variants={
            v: dict(
                lift_first=_mean(
                    [
                        o["variants"][v]["lift_first"]
                        for o in per_object.values()
                        if v in o["variants"]
                    ]
                ),
                lift_within_2=_mean(
                    [
                        o["variants"][v]["lift_within_2"]
                        for o in per_object.values()
                        if v in o["variants"]
                    ]
                ),
                objects=sum(v in o["variants"] for o in per_object.values()),
            )
            for v in names
        },
        runs=len(runs_all),
        failures=_failures(runs_all),
    )
    thesis = [THESIS_TABLE_4_6[n] for n in per_object if n in THESIS_TABLE_4_6]
    if thesis:  # the robot's rates on the same objects
        overall["thesis_lift_first"] = _mean([t["attempts"] == 1 for t in thesis])
        overall["thesis_lift_within_2"] = _mean([t["lifted"] for t in thesis])
    return dict(per_object=per_object, overall=overall, timings=timings(runs_all))


def timings(runs: list[dict]) -> dict:
    """Mean simulated and wall time (s) per mode over ``runs`` (a mode not entered counts 0),
    and the mean total per run."""
    seen = {m for a in runs for m in (*a["sim_s"], *a["wall_s"])}
    modes = [m for m in MODES if m in seen] + sorted(seen - set(MODES))
    n = max(len(runs), 1)
    per_mode = {
        m: dict(
            sim_s=sum(a["sim_s"].get(m, 0.0) for a in runs) / n,
            wall_s=sum(a["wall_s"].get(m, 0.0) for a in runs) / n,
        )
        for m in modes
    }
    return dict(
        per_mode=per_mode,
        runs=len(runs),
        sim_s_per_run=_mean([a["sim_time"] for a in runs]),
        wall_s_per_run=_mean([a.get("run_wall_s") for a in runs]),
    )


def _pct(v) -> str:
    return "—" if v is None else f"{100 * v:.0f} %"


def _thesis_cell(row) -> str:
    if row is None:
        return "—"
    return f"{'yes' if row['lifted'] else 'no'}, {row['attempts']} att., {row['mass_kg']} kg"


def print_tables(summary: dict, reference: str) -> None:
    print(f"Lift success ({reference}); F/T = wrist verdict agrees with the ground truth")
    print(
        "| object | mass | placements | lifted 1st | lifted ≤ 2 | F/T agrees | robot (Table 4.6) |"
    )
    print("|---|---|---|---|---|---|---|")
    for name, o in summary["per_object"].items():
        mass = "—" if o["mass_kg"] is None else f"{o['mass_kg']:.2f} kg"
        print(
            f"| {name} | {mass} | {o['placements']} | {_pct(o['lift_first'])} | "
            f"{_pct(o['lift_within_2'])} | {_pct(o['ft_agreement'])} "
            f"({o['runs']} run{'' if o['runs'] == 1 else 's'}) | "
            f"{_thesis_cell(o['thesis_table_4_6'])} |"
        )
    a = summary["overall"]
    robot = ""
    if "thesis_lift_first" in a:
        robot = f"{_pct(a['thesis_lift_first'])} 1st, {_pct(a['thesis_lift_within_2'])} ≤ 2"
    print(
        f"| **mean of objects** | | {a['objects']} obj. | {_pct(a['lift_first'])} | "
        f"{_pct(a['lift_within_2'])} | {_pct(a['ft_agreement'])} | {robot} |"
    )
    if len(a["variants"]) > 1:
        print("\n| variant | objects | lifted 1st (mean of objects) | lifted ≤ 2 |")
        print("|---|---|---|---|")
        for v, r in a["variants"].items():
            print(
                f"| {v} | {r['objects']} | {_pct(r['lift_first'])} | {_pct(r['lift_within_2'])} |"
            )
    if a.get("failures"):
        fails = ", ".join(f"{k} {v}" for k, v in a["failures"].items())
        print(f"\nFailure modes over {a['runs']} runs: {fails}")
    t = summary["timings"]
    print(f"\nTime per mode, mean of {t['runs']} runs")
    print("| mode | simulated s | wall s |")
    print("|---|---|---|")
    for m, r in t["per_mode"].items():
        print(f"| {m} | {r['sim_s']:.2f} | {r['wall_s']:.1f} |")
    if t["runs"]:
        print(f"| **per run** | {t['sim_s_per_run']:.1f} | {t['wall_s_per_run']:.1f} |")


def _check_writable(parser, path: Path) -> None:
    """Fails (naming ``--json``) unless ``path`` and ``<path>.jsonl`` can be written."""
    for p in (path, path.with_suffix(".jsonl")):
        if p.is_dir():
            parser.error(f"--json: {p} is a directory, expected a file path")
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            parser.error(f"--json: cannot create the folder {p.parent}: {err.strerror}")
        if not os.access(p.parent, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
            parser.error(f"--json: {p} is not writable")


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", type=Path, required=True, help="where to write the summary")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="the 8 robot-validation objects, 1 placement, default variant, 1 attempt",
    )
    parser.add_argument(
        "--objects",
        nargs="*",
        default=None,
        help="robot-validation labels, 'validation' (default), the sets 'test', 'training' and "
        "'primitives', library names or mesh files",
    )
    parser.add_argument(
        "--placements", type=int, default=None, help=f"per object (default {DEFAULT_PLACEMENTS})"
    )
    parser.add_argument("--attempts", type=int, default=None, help="runs at most (2; quick: 1)")
    parser.add_argument("--touches", type=int, default=1, help="S2 touches per run (count)")
    parser.add_argument(
        "--touches_ablation", action="store_true", help="also run every placement with 0 touches"
    )
    parser.add_argument("--close", default="coordinated", help="coordinated, naive or both")
    parser.add_argument(
        "--rater",
        default="epsilon",
        help="a rater (epsilon, robust, learned, their _env and _env_first variants, the "
        "oracles), both (ε and robust) or all",
    )
    parser.add_argument("--max_time", type=float, default=120.0, help="simulated s per run")
    parser.add_argument("--num_candidates", type=int, default=500, help="S4 grasp candidates")
    add_contact_model_arguments(parser)
    parser.add_argument("--workers", type=int, default=1, help="Ray actors (0: in-process)")
    parser.add_argument("--seed", type=int, default=0, help="seeds placements and runs")
    parser.add_argument("--resume", action="store_true", help="continue <json>.jsonl")
    cli.add_grasp_selection_arguments(parser)
    cli.add_standard_arguments(parser, objects, GRASP_OBJECT_GROUPS, keywords=GRASP_OBJECT_KEYWORDS)
    args = parser.parse_args(argv)

    choices = {"close": (*CLOSINGS, "both"), "rater": (*RATERS, "both", "all")}
    for flag, values in choices.items():
        value = getattr(args, flag)
        if value not in values:
            parser.error(f"--{flag}: expected one of {', '.join(values)}; got {value!r}")
    for flag, low in (("placements", 1), ("touches", 0), ("num_candidates", 1), ("seed", 0)):
        value = getattr(args, flag)
        if value is not None and value < low:
            parser.error(f"--{flag}: expected an integer ≥ {low}, got {value}")
    if args.attempts is not None and args.attempts not in (1, 2):
        parser.error(f"--attempts: expected 1 or 2, got {args.attempts}")
    if args.workers < 0:
        parser.error(f"--workers: expected an integer ≥ 0 (0: in-process), got {args.workers}")
    if not (math.isfinite(args.max_time) and args.max_time > 0):
        parser.error(f"--max_time: expected a positive simulated time in s, got {args.max_time}")
    try:
        names = resolve_grasp_objects(args.objects or ["validation"])
    except ValueError as err:
        parser.error(f"--objects: {err}")
    if not names:
        parser.error("--objects: expected at least one object")
    _check_writable(parser, args.json)

    placements = args.placements or (1 if args.quick else DEFAULT_PLACEMENTS)
    attempts = args.attempts or (1 if args.quick else 2)
    closings = CLOSINGS if args.close == "both" else (args.close,)
    raters = {"both": RATERS[:2], "all": RATERS}.get(args.rater, (args.rater,))
    for name in raters:  # the learned raters need weights with their head: say so now
        if name.startswith("learned"):
            try:
                rater_by_name(name)
            except ValueError as err:
                parser.error(f"--rater {name}: {err}")
    touches = list(dict.fromkeys([args.touches, 0] if args.touches_ablation else [args.touches]))
    reference = variant_name(closings[0], raters[0], touches[0])
    tasks = [  # by object, then variant: an actor reuses the diagram of (object, rater, close)
        ExecutionTask(
            object=name,
            placement=k,
            seed=args.seed,
            close=close,
            rater=rater,
            num_touches=n,
            attempts=attempts,
            max_time=float(args.max_time),
            num_candidates=args.num_candidates,
            top_only=not args.any_approach,
            min_tilt=args.min_tilt,
            priors=args.priors,
            descend_to_contact=args.descend_to_contact,
            robust_pool=args.robust_pool,
            footprint=args.footprint,
            pitch_fallback=args.pitch_fallback,
            near_rigid_threshold=args.near_rigid_threshold,
            hand_contact=args.hand_contact,
        )
        for name in names
        for rater in raters
        for close in closings
        for n in touches
        for k in range(placements)
    ]
    jsonl = args.json.with_suffix(".jsonl")
    cli.check_resume(parser, jsonl, tasks, resume=args.resume)
    t = time.perf_counter()
    records = run_tasks(
        tasks,
        "vhdrake.experiments.execution_worker:ExecutionWorker",
        jsonl,
        num_workers=args.workers,
        resume=args.resume,
        desc="grasps",
    )
    wall = time.perf_counter() - t
    results, errors = in_task_order(records, tasks)
    summary = summarise(results, reference)
    out = dict(
        config=dict(
            objects=names,
            placements=placements,
            attempts=attempts,
            touches=touches,
            close=list(closings),
            rater=list(raters),
            reference_variant=reference,
            max_time_s=args.max_time,
            num_candidates=args.num_candidates,
            top_only=not args.any_approach,
            min_tilt=args.min_tilt,
            priors=args.priors,
            descend_to_contact=args.descend_to_contact,
            robust_pool=args.robust_pool,
            footprint=args.footprint,
            pitch_fallback=args.pitch_fallback,
            near_rigid_threshold=args.near_rigid_threshold,
            hand_contact=args.hand_contact,
            workers=args.workers,
            seed=args.seed,
            quick=args.quick,
            resumed=args.resume,
            wall_s=wall,
        ),
        errors=errors,
        **summary,
        records=results,
    )
    args.json.write_text(json.dumps(out, indent=1))
    print_tables(summary, reference)
    if errors:
        print(f"{len(errors)} of {len(tasks)} tasks failed; see {args.json}", file=sys.stderr)
    print(f"wrote {args.json} ({wall:.0f} s)")


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
