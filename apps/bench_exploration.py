"""Benchmark of the next-best-touch strategies RND, GP-V and IGEF (thesis §3.6.1, Table 3.5).

Every object is explored ``--runs`` times per strategy from seeded random start positions,
to termination (80 % of the surface within 2 cm of a touch, or 10 touches without new
explored surface; safety stops at 150 touches or 10 m). Runs go to Ray actors (a local Ray by
default, ``--address`` joins a cluster); results are appended to ``<json>.runs.jsonl`` as they
arrive and ``--resume`` continues an interrupted benchmark. Writes the summary (Table 3.5 per
object and averaged, with the IGEF-vs-GP-V improvement) to ``--json`` and the plots of Fig
3.31 (explored surface over distance) and Fig 3.37 (distance vs surface area) beside it.
``--sweep`` adds an IGEF sensitivity sweep of σ1, σ3, μ3, σα (×0.5 and ×2 each) on
six objects of varied shape (``--sweep_objects``), ``--sweep_runs`` seeds each.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from vhdrake import exploration as ex
from vhdrake import objects
from vhdrake.core import cli
from vhdrake.experiments.exploration_worker import exploration_gpis
from vhdrake.experiments.runner import run_tasks
from vhdrake.experiments.tasks import ExplorationTask

QUICK_OBJECTS = ("sphere", "box", "054_softball")
METRICS = (  # key, Table 3.5 label, unit scale, unit
    ("distance", "Avg. distance covered", 100.0, "cm"),
    ("rotation_deg", "Avg. overall rotation", 1.0, "deg"),
    ("surface_rmse", "Avg. surface RMSE", 1000.0, "mm"),
    ("surface_rmse_all", "Avg. surface RMSE, all mesh parts", 1000.0, "mm"),
    ("prediction_error", "Avg. prediction error", 1000.0, "mm"),
    ("num_contacts", "Avg. number of contacts", 1.0, ""),
)
SWEEP_FACTORS = (0.5, 2.0)
# Sweep objects of varied shape: elongated, flat box, concave, thin tool, ball, box.
SWEEP_OBJECTS = (
    "011_banana",
    "026_sponge",
    "025_mug",
    "043_phillips_screwdriver",
    "054_softball",
    "box",
)


def _mean(values) -> float:
    v = np.array([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    return float(v.mean()) if len(v) else math.nan


def summarize(results: list[dict], strategies) -> dict:
    """Per-object and overall means of the Table 3.5 metrics (SI units as in the results)."""
    by_obj: dict[str, dict[str, list[dict]]] = {}
    for r in results:
        by_obj.setdefault(r["object_name"], {}).setdefault(r["strategy"], []).append(r)
    table = {}
    for name, per in sorted(by_obj.items()):
        table[name] = {
            s: {m: _mean(r[m] for r in per.get(s, [])) for m, *_ in METRICS}
            | {
                "runs": len(per.get(s, [])),
                "explored_rate": _mean(float(r["termination"] == "explored") for r in per[s]),
            }
            for s in strategies
            if s in per
        }
    overall = {}
    for s in strategies:
        # Average of per-object means, so every object weighs the same (as the thesis).
        overall[s] = {m: _mean(table[o][s][m] for o in table if s in table[o]) for m, *_ in METRICS}
        overall[s]["explored_rate"] = _mean(
            table[o][s]["explored_rate"] for o in table if s in table[o]
        )
    for s in strategies:  # medians over all runs: robust to a few runs with spurious sheets
        runs = [r for r in results if r["strategy"] == s]
        for m, *_ in METRICS:
            v = np.array([r[m] for r in runs if r[m] is not None and np.isfinite(r[m])])
            overall[s][f"median_{m}"] = float(np.median(v)) if len(v) else math.nan
    improvement = {}
    if "igef" in overall and "gpv" in overall:
        for m, *_ in METRICS:
            g, i = overall["gpv"][m], overall["igef"][m]
            improvement[m] = 1.0 - i / g if g and np.isfinite(g) else math.nan
    return {"per_object": table, "overall": overall, "igef_vs_gpv_improvement": improvement}


def markdown_table(summary: dict, strategies) -> str:
    names = {"rnd": "Random", "gpv": "GP-V", "igef": "IGEF"}
    head = "| Metric | " + " | ".join(names[s] for s in strategies) + " | IGEF vs GP-V |"
    lines = [head, "|" + "---|" * (len(strategies) + 2)]
    for m, label, scale, unit in METRICS:
        cells = [f"{summary['overall'][s][m] * scale:.1f} {unit}".strip() for s in strategies]
        imp = summary["igef_vs_gpv_improvement"].get(m, math.nan)
        lines.append(
            f"| {label} | "
            + " | ".join(cells)
            + (" | – |" if m == "num_contacts" else f" | {100 * imp:.0f} % |")
        )
    o = summary["overall"]
    for m, label, scale, unit in METRICS:
        if m not in ("distance", "surface_rmse", "prediction_error"):
            continue
        cells = [f"{o[s]['median_' + m] * scale:.1f} {unit}" for s in strategies]
        imp = "–"
        if "igef" in o and "gpv" in o:
            imp = f"{100 * (1 - o['igef']['median_' + m] / o['gpv']['median_' + m]):.0f} %"
        lines.append(
            f"| {label.replace('Avg.', 'Median')} (all runs) | " + " | ".join(cells) + f" | {imp} |"
        )
    rates = [f"{100 * o[s]['explored_rate']:.0f} %" for s in strategies]
    lines.append("| Runs reaching 80 % explored | " + " | ".join(rates) + " | – |")
    return "\n".join(lines)


def plot_progress(results, strategies, path: Path, object_name: str) -> None:
    """Fig 3.31: explored surface % over distance, light per-run curves, dashed median."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = {"rnd": "tab:blue", "gpv": "tab:orange", "igef": "tab:green"}
    fig, ax = plt.subplots(figsize=(6, 4))
    grid = np.linspace(0.0, 1.0, 1)
    for s in strategies:
        runs = [r for r in results if r["object_name"] == object_name and r["strategy"] == s]
        curves = []
        for r in runs:
            p = np.array([[0.0, 0.0]] + r["progress"])
            ax.plot(100 * p[:, 0], 100 * p[:, 1], color=colors[s], alpha=0.2, lw=0.8)
            curves.append(p)
        if curves:
            dmax = max(c[-1, 0] for c in curves)
            grid = np.linspace(0.0, dmax, 200)
            # A finished run keeps its final value beyond its end.
            vals = np.array([np.interp(grid, c[:, 0], c[:, 1]) for c in curves])
            ax.plot(
                100 * grid,
                100 * np.median(vals, axis=0),
                "--",
                color=colors[s],
                lw=2.5,
                label=f"{s.upper()} median ({len(curves)} runs)",
            )
    ax.set_xlabel("distance covered [cm]")
    ax.set_ylabel("explored surface [%]")
    ax.set_title(f"Exploration progress: {object_name} (cf. Fig 3.31)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_distance_vs_area(results, strategies, path: Path) -> dict:
    """Fig 3.37: one dot per run (distance covered vs object surface area), linear fits."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = {"rnd": "tab:blue", "gpv": "tab:orange", "igef": "tab:green"}
    fig, ax = plt.subplots(figsize=(6, 4))
    fits = {}
    for s in strategies:
        rs = [r for r in results if r["strategy"] == s]
        if not rs:
            continue
        d = np.array([r["distance"] for r in rs]) * 100
        a = np.array([r["surface_area"] for r in rs]) * 1e4
        ax.scatter(d, a, s=10, color=colors[s], alpha=0.6, label=s.upper())
        if len(np.unique(a)) > 1:
            k, c = np.polyfit(d, a, 1)
            xs = np.linspace(0, d.max(), 10)
            ax.plot(xs, k * xs + c, color=colors[s], lw=1.5)
            fits[s] = {"slope_cm2_per_cm": float(k), "intercept_cm2": float(c)}
    ax.set_xlabel("distance covered [cm]")
    ax.set_ylabel("object surface area [cm²]")
    ax.set_title("Distance covered vs surface area (cf. Fig 3.37)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return fits


def add_gpis_arguments(parser: argparse.ArgumentParser) -> None:
    """``--radius_min`` / ``--radius_factor``: the exploration GPIS's thin-plate R."""
    parser.add_argument(
        "--radius_min",
        type=float,
        default=None,
        help="lower bound on the GPIS thin-plate R, m (default: FingertipExplorationParams')",
    )
    parser.add_argument(
        "--radius_factor",
        type=float,
        default=None,
        help="GPIS thin-plate R as a multiple of the data extent "
        "(default: FingertipExplorationParams')",
    )


def gpis_worker_kwargs(parser: argparse.ArgumentParser, args) -> dict:
    """The checked GPIS arguments as :class:`ExplorationWorker` keyword arguments."""
    for flag, value, what in (
        ("--radius_min", args.radius_min, "a positive length in m"),
        ("--radius_factor", args.radius_factor, "a positive number"),
    ):
        if value is not None and not (math.isfinite(value) and value > 0):
            parser.error(f"{flag}: expected {what}, got {value}")
    return {"gpis_radius_min": args.radius_min, "gpis_radius_factor": args.radius_factor}


def gpis_report(gpis_kwargs: dict) -> dict:
    """The thin-plate R setting the workers ran with, defaults resolved, for a report."""
    gpis = exploration_gpis(gpis_kwargs["gpis_radius_min"], gpis_kwargs["gpis_radius_factor"])
    return {"gpis_radius_min": gpis.radius_min, "gpis_radius_factor": gpis.radius_factor}


def check_objects(parser: argparse.ArgumentParser, names, collision: str = "coacd") -> None:
    """Fail fast on a bad object name, and build the CoACD caches before the workers start."""
    for n in names:
        try:
            objects.load(n, collision=collision)
        except (ValueError, FileNotFoundError) as err:
            parser.error(f"--objects: {err}")


def sweep_tasks(objects_, runs) -> list[ExplorationTask]:
    base = ex.IgefParams()
    tasks = []
    for name in ("sigma1", "sigma3", "mu3", "sigma_alpha"):
        for f in SWEEP_FACTORS:
            over = {name: getattr(base, name) * f}
            for o in objects_:
                for seed in range(runs):
                    tasks.append(ExplorationTask(object=o, strategy="igef", seed=seed, igef=over))
    return tasks


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--json",
        type=cli.output_file(make_parents=True),
        required=True,
        help="summary output path (.json)",
    )
    parser.add_argument("--quick", action="store_true", help=f"objects {QUICK_OBJECTS}, 2 runs")
    parser.add_argument("--objects", nargs="*", help="object names (default: EXPLORATION_SET)")
    parser.add_argument(
        "--runs", type=cli.positive_int, default=None, help="runs per object and strategy"
    )
    parser.add_argument("--strategies", nargs="*", default=list(ex.STRATEGIES))
    parser.add_argument(
        "--workers", type=cli.nonnegative_int, default=None, help="Ray actors (0: in-process)"
    )
    parser.add_argument("--address", default=None, help="Ray cluster address to join")
    parser.add_argument("--resume", action="store_true", help="continue <json>.runs.jsonl")
    parser.add_argument("--sweep", action="store_true", help="add the IGEF sensitivity sweep")
    parser.add_argument(
        "--sweep_runs", type=cli.positive_int, default=3, help="sweep runs per object"
    )
    parser.add_argument(
        "--sweep_objects",
        nargs="*",
        default=None,
        help=f"sweep objects (default: those of {SWEEP_OBJECTS} in the set, else the first 3)",
    )
    parser.add_argument("--collision", default="coacd", choices=("coacd", "convex_hull"))
    parser.add_argument("--plot_object", default=None, help="object of the Fig 3.31 plot")
    add_gpis_arguments(parser)
    cli.add_standard_arguments(parser, objects)
    args = parser.parse_args(argv)
    for s in args.strategies:
        if s not in ex.STRATEGIES:
            parser.error(f"--strategies: unknown strategy {s!r} (choose from {ex.STRATEGIES})")
    gpis_kwargs = gpis_worker_kwargs(parser, args)
    names = list(args.objects or (QUICK_OBJECTS if args.quick else objects.EXPLORATION_SET))
    runs = args.runs or (2 if args.quick else 10)
    check_objects(parser, names, args.collision)

    out = Path(args.json)
    runs_path = out.with_suffix(".runs.jsonl")
    tasks = [
        ExplorationTask(object=o, strategy=s, seed=seed)
        for o in names
        for seed in range(runs)
        for s in args.strategies
    ]
    sweep_objs = args.sweep_objects or [o for o in SWEEP_OBJECTS if o in names] or names[:3]
    if missing := sorted(set(sweep_objs) - set(names)):  # the default row comes from main runs
        parser.error(f"--sweep_objects: {missing} are not among the benchmark's objects")
    if args.sweep:
        tasks += sweep_tasks(sweep_objs, args.sweep_runs)
    worker_kwargs = {"collision": args.collision, **gpis_kwargs}
    cli.check_resume(parser, runs_path, tasks, worker_kwargs, resume=args.resume)
    t0 = time.time()
    records = run_tasks(
        tasks,
        "vhdrake.experiments.exploration_worker:ExplorationWorker",
        runs_path,
        worker_kwargs=worker_kwargs,
        num_workers=args.workers,
        address=args.address,
        resume=args.resume,
        desc="explorations",
    )
    errors = [r for r in records if "error" in r]
    finished = [
        (ExplorationTask.from_dict(r["task"]), r["result"]) for r in records if "result" in r
    ]
    main_runs = [result for task, result in finished if task.igef is None]
    summary = summarize(main_runs, args.strategies)
    plot_obj = args.plot_object or ("054_softball" if "054_softball" in names else names[0])
    progress_png = out.with_name(out.stem + "_progress.png")
    area_png = out.with_name(out.stem + "_distance_vs_area.png")
    plot_progress(main_runs, args.strategies, progress_png, plot_obj)
    fits = plot_distance_vs_area(main_runs, args.strategies, area_png)
    sweep = {}
    if args.sweep:
        base = {
            "igef": {
                m: _mean(
                    r[m]
                    for r in main_runs
                    if r["strategy"] == "igef"
                    and r["object_name"] in sweep_objs
                    and r["seed"] < args.sweep_runs
                )
                for m, *_ in METRICS
            }
        }
        sweep["default"] = base["igef"] | {"params": ex.IgefParams().__dict__}
        for task, result in finished:
            if task.igef is not None:
                ((k, v),) = task.igef.items()
                sweep.setdefault(f"{k}={v:g}", []).append(result)
        sweep = {
            k: (
                v
                if k == "default"
                else {m: _mean(x[m] for x in v) for m, *_ in METRICS} | {"runs": len(v)}
            )
            for k, v in sweep.items()
        }
    walls = [r["wall_time"] for r in main_runs]
    report = {
        "objects": names,
        "runs_per_strategy": runs,
        "strategies": args.strategies,
        "collision": args.collision,
        **gpis_report(gpis_kwargs),
        "total_runs": len(main_runs),
        "failed_runs": [{"task": e["task"], "error": e["error"]} for e in errors],
        "elapsed_s": time.time() - t0,
        "mean_wall_time_per_run_s": _mean(walls),
        "max_wall_time_per_run_s": float(max(walls)) if walls else math.nan,
        "table_3_5": summary,
        "table_3_5_markdown": markdown_table(summary, args.strategies),
        "fig_3_37_fits": fits,
        "sensitivity_sweep": sweep,
        "plots": [str(progress_png), str(area_png)],
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    cli.write_text_atomic(out, json.dumps(report, indent=1, default=float))
    print(report["table_3_5_markdown"])
    print(f"{len(main_runs)} runs, {len(errors)} failed; summary in {out}")


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
