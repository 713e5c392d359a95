"""Benchmark: does the arm reach the pre-grasp poses its IK says it can (S6's transit)?

For each object (default: the robot-validation set, thesis Table 4.6) resting at the grasp
app's spot (``grasp.yaml``), grasp candidates are planned on the true mesh with the table;
the top grasps (approach within 60° of straight down, as the grasp supervisor keeps them)
whose pre-grasp pose (9 cm behind the coordinated trajectory's start pose) the right arm's IK
reaches within the joint limits are commanded to the station's Cartesian/null-space
controller as ``X_WG_desired`` from the nominal posture, with the candidate's pre-shape, for
``--settle`` s. A pose counts as reached within 5 mm and 0.05 rad. Two controllers on the same
poses in one run: ``handoff`` (the default: a joint at its limit that the solution drives
into it leaves the Jacobian, ``CartesianGains.limit_margin``) and ``stall`` (without: the
clipped command stops at the limit, the controller before this benchmark).

One task per (object, controller, pose) (``experiments.reach_worker``) on Ray actors
(``--workers``; 0 = in-process); records go to ``<json>.jsonl`` as they finish, and
``--resume`` continues an interrupted run (refused for another config).

Example: ``python apps/bench_reach.py --json results/bench_reach.json`` (``--quick``: 2
objects × 4 poses).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from vhdrake import objects
from vhdrake.core import cli
from vhdrake.experiments.reach_worker import CONTROLLERS
from vhdrake.experiments.runner import in_task_order, run_tasks
from vhdrake.experiments.tasks import ReachTask

POSITION_TOL, ANGLE_TOL = 0.005, 0.05  # m, rad: "reached"
QUICK_OBJECTS = ("multimeter", "aluminum_profile")


def summarise(records: list[dict], names: list[str]) -> dict:
    """Per controller: poses, the fraction reached and the median position error (m), also
    per object."""
    summary = {}
    for ctrl in CONTROLLERS:
        rows = [r for r in records if r["controller"] == ctrl]
        per = {}
        for name in names:
            mine = [r for r in rows if r["object"] == name]
            per[name] = dict(
                poses=len(mine),
                reached=float(np.mean([_reached(r) for r in mine])) if mine else None,
                median_error_m=float(np.median([r["error_m"] for r in mine])) if mine else None,
            )
        summary[ctrl] = dict(
            poses=len(rows),
            reached=float(np.mean([_reached(r) for r in rows])) if rows else None,
            median_error_m=float(np.median([r["error_m"] for r in rows])) if rows else None,
            per_object=per,
        )
    return summary


def _reached(r: dict) -> bool:
    return r["error_m"] < POSITION_TOL and r["error_rad"] < ANGLE_TOL


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--json", type=cli.output_file(make_parents=True), required=True)
    p.add_argument("--quick", action="store_true", help="2 objects × 4 poses")
    p.add_argument("--objects", nargs="+", default=None, help="labels or library names")
    p.add_argument("--poses", type=cli.positive_int, default=None, help="per object (8)")
    p.add_argument("--settle", type=cli.positive_float, default=8.0, help="s per pose")
    p.add_argument("--seed", type=cli.nonnegative_int, default=0, help="planner seed")
    p.add_argument("--workers", type=cli.nonnegative_int, default=1, help="Ray actors (0: none)")
    p.add_argument("--resume", action="store_true", help="continue <json>.jsonl")
    p.add_argument("--no_progress", action="store_true")
    cli.add_debug_argument(p)
    cli.add_standard_arguments(p, objects, ("validation", *cli.LIBRARY_GROUPS))
    args = p.parse_args(argv)
    if args.objects is None:
        args.objects = list(QUICK_OBJECTS if args.quick else objects.ROBOT_VALIDATION_SET)
    if args.poses is None:
        args.poses = 4 if args.quick else 8
    tasks = [
        ReachTask(object=n, pose=k, poses=args.poses, seed=args.seed, settle=args.settle,
                  controller=c)
        for n in args.objects
        for c in CONTROLLERS
        for k in range(args.poses)
    ]  # fmt: skip
    jsonl = args.json.with_suffix(".jsonl")
    cli.check_resume(p, jsonl, tasks, resume=args.resume)
    t0 = time.perf_counter()
    records = run_tasks(
        tasks,
        "vhdrake.experiments.reach_worker:ReachWorker",
        jsonl,
        num_workers=args.workers,
        resume=args.resume,
        desc="poses",
        progress=not args.no_progress,
    )
    results, errors = in_task_order(records, tasks)
    runs = [r for r in results if r["error_m"] is not None]
    out = dict(
        config=dict(
            objects=list(args.objects),
            poses_per_object=args.poses,
            settle_s=args.settle,
            seed=args.seed,
            workers=args.workers,
            quick=args.quick,
            resumed=args.resume,
            tolerance=dict(position_m=POSITION_TOL, angle_rad=ANGLE_TOL),
            wall_s=time.perf_counter() - t0,
        ),
        errors=errors,
        controllers=summarise(runs, args.objects),
        runs=runs,
    )
    cli.write_text_atomic(args.json, json.dumps(out, indent=1))
    print("| controller | poses | reached (5 mm, 0.05 rad) | median error |")
    print("|---|---|---|---|")
    for ctrl, s in out["controllers"].items():
        med = s["median_error_m"]
        print(
            f"| {ctrl} | {s['poses']} | {100 * (s['reached'] or 0):.0f} % | "
            f"{'—' if med is None else f'{1000 * med:.1f} mm'} |"
        )
    if errors:
        print(f"{len(errors)} of {len(tasks)} tasks failed; see {args.json}", file=sys.stderr)
    print(f"wrote {args.json} ({out['config']['wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
