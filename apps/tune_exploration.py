"""Grid of IGEF tunings on the exploration set: how the defaults of ``IgefParams`` were chosen.

Each variant (a JSON object of :class:`~vhdrake.exploration.IgefParams` overrides; ``{}`` is
the current default) explores every object of the set with IGEF from seeds ``0 ..
--seeds - 1`` (the first seeds of ``bench_exploration.py``, whose later seeds stay held out).
Runs go through :mod:`vhdrake.experiments.runner` (Ray actors, ``<json>.runs.jsonl``, ``--resume``).
Writes, per variant, the means over objects of per-object means (as Table 3.5) to ``--json``
and prints them as a table::

    python apps/tune_exploration.py --json results/tune_exploration.json \\
        --variants '[{}, {"sigma1": 0.045, "mu3": 0.04}]'
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from bench_exploration import add_gpis_arguments, check_objects, gpis_report, gpis_worker_kwargs

from vhdrake import exploration as ex
from vhdrake import objects
from vhdrake.core import cli
from vhdrake.experiments.runner import run_tasks
from vhdrake.experiments.tasks import ExplorationTask

QUICK_OBJECTS = ("sphere", "box")
METRICS = ("surface_rmse", "distance", "num_contacts", "prediction_error")


def parse_variants(text: str) -> list[dict]:
    """The ``--variants`` JSON list, each entry checked against IgefParams."""
    try:
        variants = json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f"--variants: not valid JSON ({err})") from None
    if not isinstance(variants, list) or not all(isinstance(v, dict) for v in variants):
        raise ValueError("--variants: expected a JSON list of objects")
    for v in variants:
        try:
            ex.IgefParams(**v)
        except TypeError as err:
            raise ValueError(f"--variants: {v} is not a set of IgefParams fields ({err})") from None
    return variants


def summarize(records: list[dict]) -> list[dict]:
    """Per variant: means over objects of the per-object means, and the explored rate."""
    by: dict[str, dict[str, list[dict]]] = {}
    for r in records:
        if "result" in r:
            task = ExplorationTask.from_dict(r["task"])
            key = json.dumps(task.igef or {}, sort_keys=True)
            by.setdefault(key, {}).setdefault(task.object, []).append(r["result"])
    rows = []
    for key, per in by.items():
        row = {"igef": json.loads(key), "runs": sum(len(v) for v in per.values())}
        for m in METRICS:
            row[m] = float(np.mean([np.nanmean([x[m] for x in runs]) for runs in per.values()]))
        row["explored_rate"] = float(
            np.mean([x["termination"] == "explored" for runs in per.values() for x in runs])
        )
        rows.append(row)
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--json",
        type=cli.output_file(make_parents=True),
        required=True,
        help="summary output path (.json)",
    )
    parser.add_argument("--variants", default="[{}]", help="JSON list of IgefParams overrides")
    parser.add_argument(
        "--seeds", type=cli.positive_int, default=3, help="seeds 0 .. N-1 per object"
    )
    parser.add_argument("--objects", nargs="*", help="object names (default: EXPLORATION_SET)")
    parser.add_argument("--quick", action="store_true", help=f"objects {QUICK_OBJECTS}, 1 seed")
    add_gpis_arguments(parser)
    parser.add_argument(
        "--workers", type=cli.nonnegative_int, default=None, help="Ray actors (0: in-process)"
    )
    parser.add_argument("--address", default=None, help="Ray cluster address to join")
    parser.add_argument("--resume", action="store_true", help="continue <json>.runs.jsonl")
    cli.add_standard_arguments(parser, objects)
    args = parser.parse_args(argv)
    try:
        variants = parse_variants(args.variants)
    except ValueError as err:
        parser.error(str(err))
    if args.seeds < 1:
        parser.error(f"--seeds: expected at least 1, got {args.seeds}")
    gpis_kwargs = gpis_worker_kwargs(parser, args)
    names = list(args.objects or (QUICK_OBJECTS if args.quick else objects.EXPLORATION_SET))
    seeds = 1 if args.quick else args.seeds
    check_objects(parser, names)
    out = Path(args.json)
    tasks = [
        ExplorationTask(object=o, strategy="igef", seed=s, igef=v)
        for v in variants
        for o in names
        for s in range(seeds)
    ]
    runs_path = out.with_suffix(".runs.jsonl")
    cli.check_resume(parser, runs_path, tasks, gpis_kwargs, resume=args.resume)
    records = run_tasks(
        tasks,
        "vhdrake.experiments.exploration_worker:ExplorationWorker",
        runs_path,
        worker_kwargs=gpis_kwargs,
        num_workers=args.workers,
        address=args.address,
        resume=args.resume,
        desc="tuning runs",
    )
    errors = [r for r in records if "error" in r]
    rows = summarize(records)
    report = {
        "objects": names,
        "seeds": seeds,
        **gpis_report(gpis_kwargs),
        "variants": rows,
        "failed_runs": [{"task": e["task"], "error": e["error"]} for e in errors],
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    cli.write_text_atomic(out, json.dumps(report, indent=1))
    print("| IGEF overrides | surface RMSE | distance | contacts | explored |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {json.dumps(r['igef'], sort_keys=True) if r['igef'] else 'default'} "
            f"| {1e3 * r['surface_rmse']:.2f} mm | {1e2 * r['distance']:.1f} cm "
            f"| {r['num_contacts']:.1f} | {100 * r['explored_rate']:.0f} % |"
        )
    print(f"{sum(r['runs'] for r in rows)} runs, {len(errors)} failed; summary in {out}")


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
