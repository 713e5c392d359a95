"""Benchmark: which footprint grasps lift, executed on the station with physics, and what their
P(FC) labels say about them.

For each object (default: eight training objects; ``--objects`` takes robot-validation
labels, library names, ``validation`` or ``test``), at ``--placements`` random placements of
the grasp app's spot (``grasp.yaml``, xy within ±3 cm, random yaw;
``execution_worker.placement``), and for every (reach, depth, min height, pre-shape) of the
grid, the footprint grasp on the centre line of the object's **true** footprint
(``grasping.footprint``: straight down, fingers along the footprint's minor axis, the TCP
``depth`` m below the local top but at least ``min height`` above the table, and ``reach`` m
beyond the centre) that the right arm reaches (either finger direction) is executed by
:class:`~vhdrake.station.grasp_execution.GraspExecution`: the hand pre-shaped 5 cm above the
pose, down to it in 1 s as the pipeline's DESCEND, closed at once, lifted 10 cm, held 1 s,
judged on the ground truth (``--close descend``; ``naive`` and ``coordinated`` start at the
pose, as ``bench_label_validity`` does). Each executed grasp also
gets its training labels on the true mesh with the table (P(FC) and P(FC_env), 16
perturbations), so the table shows whether the labels see what the physics does. Objects
taller than ``FootprintParams.max_height`` get no footprint grasp ("no pose").

One task per grasp (``experiments.footprint_worker``) on Ray actors (``--workers``; 0 =
in-process); records go to ``<json>.jsonl`` as they finish, and ``--resume`` continues an
interrupted run (refused for another config).

Example: ``python apps/bench_footprint.py --json results/bench_footprint_training.json``
(``--quick``: 2 objects, a 2 × 2 grid).
"""

from __future__ import annotations

import argparse
import itertools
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
from vhdrake.experiments.footprint_worker import KEY_POINTS, PRESHAPES
from vhdrake.experiments.runner import in_task_order, run_tasks
from vhdrake.experiments.tasks import FootprintTask
from vhdrake.grasping.footprint import FootprintParams
from vhdrake.learning.metrics import roc_auc

TRAINING_OBJECTS = (
    "008_pudding_box",
    "036_wood_block",
    "061_foam_brick",
    "011_banana",
    "043_phillips_screwdriver",
    "025_mug",
    "044_flat_screwdriver",
    "033_spatula",
)
QUICK_OBJECTS = ("008_pudding_box", "061_foam_brick")
GOOD_PFC = 0.8  # "truly good" label


def _rate(rows: list[dict]) -> dict:
    done = [r for r in rows if r["status"] == "executed"]
    return dict(
        executed=len(done),
        lifted=int(sum(r["lifted"] for r in done)),
        lift_rate=float(np.mean([r["lifted"] for r in done])) if done else None,
    )


def _cell(r: dict) -> tuple:
    """A record's grid cell (reach, depth, min height, pre-shape)."""
    return r["reach"], r["depth"], r["min_height"], r["preshape"]


def summarise(records: list[dict], args) -> dict:
    grid = {}
    for cell in itertools.product(args.reach, args.depth, args.min_height, args.preshape):
        rows = [r for r in records if _cell(r) == cell]
        reach, depth, low, shape = cell
        grid[f"reach {reach:g} m, depth {depth:g} m, min height {low:g} m, {shape}"] = _rate(rows)
    per_object = {}
    for name in args.objects:
        rows = [r for r in records if r["object"] == name]
        per_object[name] = dict(
            **_rate(rows),
            no_pose=sum(r["status"] == "no pose" for r in rows),
            unreachable=sum(r["status"] == "unreachable" for r in rows),
        )
    done = [r for r in records if r["status"] == "executed"]
    lifted = np.array([r["lifted"] for r in done], dtype=bool)
    pfc = np.array([r["pfc"] for r in done])
    good = pfc > GOOD_PFC
    labels = dict(
        executed=len(done),
        lifted=int(lifted.sum()),
        pfc_above_0_8=int(good.sum()),
        lifted_with_pfc_above_0_8=int((lifted & good).sum()),
        lifted_with_pfc_at_most_0_8=int((lifted & ~good).sum()),
        lifted_with_pfc_0=int((lifted & (pfc == 0)).sum()),
        roc_auc_pfc=roc_auc(pfc, lifted) if 0 < lifted.sum() < len(lifted) else None,
    )
    return dict(grid=grid, per_object=per_object, labels=labels)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--json", type=cli.output_file(make_parents=True), required=True)
    p.add_argument("--quick", action="store_true", help="2 objects, a 2 × 2 grid")
    p.add_argument(
        "--objects", nargs="+", default=None, help="labels, sets, library names or mesh files"
    )
    p.add_argument("--placements", type=cli.positive_int, default=2, help="per object")
    p.add_argument("--reach", type=cli.nonnegative_float, nargs="+", default=None, help="m (grid)")
    p.add_argument("--depth", type=cli.nonnegative_float, nargs="+", default=None, help="m (grid)")
    p.add_argument(
        "--min_height",
        type=cli.nonnegative_float,
        nargs="+",
        default=[FootprintParams().min_height],
        help="lowest TCP height above the table, m (grid; default: the family's)",
    )
    p.add_argument("--preshape", nargs="+", choices=tuple(PRESHAPES), default=None, help="(grid)")
    p.add_argument(
        "--close",
        choices=tuple(KEY_POINTS),
        default="descend",
        help="descend: the last 5 cm down to the pose, then close (the pipeline's way)",
    )
    p.add_argument("--seed", type=cli.nonnegative_int, default=0, help="seeds placements")
    p.add_argument("--workers", type=cli.nonnegative_int, default=1, help="Ray actors (0: none)")
    p.add_argument("--resume", action="store_true", help="continue <json>.jsonl")
    p.add_argument("--no_progress", action="store_true")
    cli.add_debug_argument(p)
    cli.add_standard_arguments(p, objects, GRASP_OBJECT_GROUPS, keywords=GRASP_OBJECT_KEYWORDS)
    args = p.parse_args(argv)
    if args.objects is None:
        args.objects = list(QUICK_OBJECTS if args.quick else TRAINING_OBJECTS)
    if args.reach is None:
        args.reach = [0.06, 0.08] if args.quick else [0.04, 0.06, 0.08, 0.10]
    if args.depth is None:
        args.depth = [0.01, 0.02] if args.quick else [0.0, 0.01, 0.02, 0.03]
    if args.preshape is None:
        args.preshape = ["open"] if args.quick else list(PRESHAPES)
    if args.quick:
        args.placements = 1
    try:
        args.objects = resolve_grasp_objects(args.objects)
    except ValueError as err:
        p.error(f"--objects: {err}")
    cells = list(itertools.product(args.reach, args.depth, args.min_height, args.preshape))
    tasks = [
        FootprintTask(
            object=name,
            placement=k,
            seed=args.seed,
            reach=reach,
            depth=depth,
            min_height=low,
            preshape=shape,
            close=args.close,
        )
        for name in args.objects
        for k in range(args.placements)
        for reach, depth, low, shape in cells
    ]
    jsonl = args.json.with_suffix(".jsonl")
    cli.check_resume(p, jsonl, tasks, resume=args.resume)
    t0 = time.perf_counter()
    records = run_tasks(
        tasks,
        "vhdrake.experiments.footprint_worker:FootprintWorker",
        jsonl,
        num_workers=args.workers,
        resume=args.resume,
        desc="grasps",
        progress=not args.no_progress,
    )
    records, errors = in_task_order(records, tasks)
    out = dict(
        config=dict(
            objects=list(args.objects),
            placements=args.placements,
            reach_m=list(args.reach),
            depth_m=list(args.depth),
            min_height_m=list(args.min_height),
            preshape=list(args.preshape),
            close=args.close,
            seed=args.seed,
            workers=args.workers,
            quick=args.quick,
            resumed=args.resume,
            wall_s=time.perf_counter() - t0,
        ),
        errors=errors,
        **summarise(records, args),
        records=records,
    )
    cli.write_text_atomic(args.json, json.dumps(out, indent=1))
    print("| reach, depth, min height, pre-shape | executed | lifted |")
    print("|---|---|---|")
    for key, g in out["grid"].items():
        print(f"| {key} | {g['executed']} | {g['lifted']} |")
    print("| object | executed | lifted | no pose | unreachable |")
    print("|---|---|---|---|---|")
    for name, g in out["per_object"].items():
        print(f"| {name} | {g['executed']} | {g['lifted']} | {g['no_pose']} | {g['unreachable']} |")
    lab = out["labels"]
    print(
        f"labels: {lab['lifted']} of {lab['executed']} lifted; P(FC) > 0.8 on "
        f"{lab['pfc_above_0_8']} ({lab['lifted_with_pfc_above_0_8']} lifted); lifted with "
        f"P(FC) ≤ 0.8: {lab['lifted_with_pfc_at_most_0_8']} (P(FC) = 0: "
        f"{lab['lifted_with_pfc_0']}); ROC AUC of P(FC) {lab['roc_auc_pfc']}"
    )
    if errors:
        print(f"{len(errors)} of {len(tasks)} tasks failed; see {args.json}", file=sys.stderr)
    print(f"wrote {args.json} ({out['config']['wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
