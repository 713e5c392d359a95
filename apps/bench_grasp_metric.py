"""Benchmark: the learned grasp metric vs the planner's ε baseline (Fig 4.7, issue 12 §5).

Each object (default: the 12 test objects ``objects.TEST_SET_YCB``) × ``--orientations``
(default 5) gives ONE scene, made exactly as the training data generator makes a scene
(:mod:`vhdrake.experiments.grasp_metric_eval`: random yaw on the station table at nominal
scale, S1 render, 0…5 S2 touches drawn uniformly, the fused GPIS with the scene priors,
``--num_candidates`` S4 candidates, their ground-truth P(FC) with the table, 16 perturbations).
Both metrics rate **the same candidates**:

* **baseline** — the planner's ε (L1 force-closure quality on the GPIS estimate's mesh);
  a candidate is *selected* when ε > 0, i.e. the hand closed on the estimate is in force
  closure (the thesis's §4.4.1 baseline rule, as ``apps/bench_candidates.py``'s default);
* **learned** — P_G of the shipped network (``LearnedRater.load()``); selected when P_G > 0.95.

A grasp succeeds when its ground-truth P(FC) > 0.8. Per object and as the mean of objects:
precision (share of the selected that succeed), failure rate (1 − precision), number and
fraction selected, top-1 success (the share of scenes whose highest-scored candidate succeeds;
every scene with candidates counts, ties go to the first planned) and the mean true P(FC) of
those top-1 candidates, and the ROC AUC of each score against success (pooled over the
object's scenes). The mean of objects averages each metric over the objects where it is
defined (precision and failure rate: only objects with something selected; the JSON's
``per_object`` says which). The bar plot of the failure rates (like Fig 4.7; "none" marks a
metric that selected nothing, the number over a bar is how many it selected) goes to
``<json>.png``, the per-scene records to ``<json>.jsonl`` (``vhdrake.experiments.runner``;
``--workers`` Ray actors, 0 = in-process; ``--resume`` continues an interrupted run, also one
with more orientations or objects than the first). ``--quick``: 1 orientation × 200 candidates.

``--touch_sweep`` (Table 4.5): every orientation is made ``--max_touches`` + 1 times, with
exactly 0, 1, … S2 touches (same yaw, same sensing seeds); per touch count, as the mean of
objects, the top-1 success of each metric and the mean true P(FC) of the top-1 candidates
(JSON ``touch_table``, a second markdown table, a line plot ``<json>.touches.png``). The
Fig 4.7 figures then pool all touch counts.

Example: ``python apps/bench_grasp_metric.py --quick --workers 0 --json results/x.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from vhdrake import objects
from vhdrake.core import cli
from vhdrake.experiments.grasp_metric_eval import MetricEvalTask
from vhdrake.experiments.runner import run_tasks, task_key
from vhdrake.learning import metrics

THRESHOLD_PFC = 0.8  # a grasp succeeds above this ground-truth P(FC)
SELECT = {"baseline": ("epsilon", 0.0), "learned": ("p_g", 0.95)}  # score key, select above
METRICS = (
    "precision",
    "failure_rate",
    "selected",
    "fraction_selected",
    "top1_success",
    "top1_mean_pfc",
    "roc_auc",
    "average_precision",
)
PR_POINTS = 300  # at most this many points of each precision–recall curve in the JSON


def roc_auc(score: np.ndarray, good: np.ndarray) -> float | None:
    """ROC AUC of ``score`` for ``good`` (:func:`vhdrake.learning.metrics.roc_auc`); None
    when a class is empty."""
    auc = metrics.roc_auc(score, good)
    return None if np.isnan(auc) else auc


def average_precision(score: np.ndarray, good: np.ndarray) -> float | None:
    """Average precision of ``score`` for ``good``; None without a positive."""
    ap = metrics.precision_recall_curve(score, good)["ap"]
    return None if np.isnan(ap) else ap


def pr_curves(results: list[dict]) -> dict:
    """Per metric, the precision–recall curve pooled over all candidates of all scenes
    (thinned to ≤ ``PR_POINTS`` points), its average precision, and the operating point of
    the selection rule (``SELECT``)."""
    scenes = [s for s in results if s["num_candidates"]]
    if not scenes:
        return {}
    good = np.concatenate([s["pfc"] for s in scenes]) > THRESHOLD_PFC
    out = {}
    for rater, (key, threshold) in SELECT.items():
        score = np.concatenate([s[key] for s in scenes])
        c = metrics.precision_recall_curve(score, good)
        keep = np.unique(np.linspace(0, len(c["recall"]) - 1, PR_POINTS).astype(int))
        keep = keep[keep >= 0]  # no positive: empty curves
        sel = score > threshold
        out[rater] = dict(
            average_precision=None if np.isnan(c["ap"]) else c["ap"],
            recall=c["recall"][keep].tolist(),
            precision=c["precision"][keep].tolist(),
            threshold=c["threshold"][keep].tolist(),
            rule=dict(
                precision=float(good[sel].mean()) if sel.any() else None,
                recall=float((good & sel).sum() / good.sum()) if good.any() else None,
            ),
        )
    return out


def plot_pr(curves: dict, path: Path) -> None:
    """The pooled precision–recall curves of ``pr_curves``, each rule's point marked, to
    ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.8, 3.8))
    for rater, label in (("baseline", "ε (baseline)"), ("learned", "learned P_G")):
        c = curves.get(rater)
        if not c or not c["recall"]:
            continue
        ap = c["average_precision"]
        (line,) = ax.step(c["recall"], c["precision"], where="post", label=f"{label}, AP {ap:.2f}")
        r = c["rule"]
        if r["precision"] is not None:
            rule = "{} > {:g}".format(*SELECT[rater])
            ax.plot(r["recall"], r["precision"], "o", color=line.get_color(), label=rule)
    ax.set_xlabel("recall (of the candidates with P(FC) > 0.8)")
    ax.set_ylabel("precision")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.02)
    ax.set_title("precision–recall, all test candidates pooled", fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def rater_metrics(scenes: list[dict], key: str, threshold: float) -> dict:
    """The metrics of one score over the scenes of one object (see the module docstring)."""
    scenes = [s for s in scenes if s["num_candidates"]]
    if not scenes:
        return dict.fromkeys(METRICS)
    pfc = np.concatenate([s["pfc"] for s in scenes])
    score = np.concatenate([s[key] for s in scenes])
    good, sel = pfc > THRESHOLD_PFC, score > threshold
    top = np.array([s["pfc"][int(np.argmax(s[key]))] for s in scenes])
    precision = float(np.mean(good[sel])) if sel.any() else None
    return dict(
        precision=precision,
        failure_rate=None if precision is None else 1.0 - precision,
        selected=int(sel.sum()),
        fraction_selected=float(np.mean(sel)),
        top1_success=float(np.mean(top > THRESHOLD_PFC)),
        top1_mean_pfc=float(np.mean(top)),
        roc_auc=roc_auc(score, good),
        average_precision=average_precision(score, good),
    )


def _mean(values) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.mean(v)) if v else None


def summarise(results: list[dict], names: list[str]) -> dict:
    per_object = {}
    for name in names:
        scenes = [r for r in results if r["object"] == name]
        pfc = np.concatenate([r["pfc"] for r in scenes]) if scenes else np.zeros(0)
        per_object[name] = dict(
            scenes=len(scenes),
            candidates=int(len(pfc)),
            fraction_truly_good=float(np.mean(pfc > THRESHOLD_PFC)) if len(pfc) else None,
            **{r: rater_metrics(scenes, *SELECT[r]) for r in SELECT},
        )
    rows = list(per_object.values())
    mean = dict(
        scenes=sum(r["scenes"] for r in rows),
        candidates=sum(r["candidates"] for r in rows),
        fraction_truly_good=_mean(r["fraction_truly_good"] for r in rows),
    )
    for rater in SELECT:
        mean[rater] = {m: _mean(r[rater][m] for r in rows) for m in METRICS}
        fr = [
            r[rater]["fraction_selected"] for r in rows if r[rater]["fraction_selected"] is not None
        ]
        mean[rater]["min_fraction_selected"] = min(fr) if fr else None
    return dict(per_object=per_object, mean_of_objects=mean, pr_curves=pr_curves(results))


def touch_table(results: list[dict], names: list[str], max_touches: int) -> list[dict]:
    """Table 4.5: per requested touch count 0…``max_touches``, the scenes, the touches made
    (mean), and per metric the top-1 success and top-1 mean true P(FC), mean of objects."""
    rows = []
    for k in range(max_touches + 1):
        scenes = [r for r in results if r["n_touches"] == k]
        row = dict(
            touches=k,
            scenes=len(scenes),
            touches_made=_mean(r["num_touches"] for r in scenes),
        )
        for rater, (key, threshold) in SELECT.items():
            per = [
                rater_metrics([r for r in scenes if r["object"] == n], key, threshold)
                for n in names
            ]
            row[rater] = {m: _mean(x[m] for x in per) for m in ("top1_success", "top1_mean_pfc")}
        rows.append(row)
    return rows


def print_touch_table(rows: list[dict]) -> None:
    print(
        "| touches | scenes | touches made | top-1 success ε / learned | top-1 P(FC) ε / learned |"
    )
    print("|---|---|---|---|---|")
    for r in rows:
        b, lr = r["baseline"], r["learned"]
        made = "—" if r["touches_made"] is None else f"{r['touches_made']:.1f}"
        print(
            f"| {r['touches']} | {r['scenes']} | {made} | {_fmt(b['top1_success'])} / "
            f"{_fmt(lr['top1_success'])} | {_fmt(b['top1_mean_pfc'], False)} / "
            f"{_fmt(lr['top1_mean_pfc'], False)} |"
        )


def plot_touch_table(rows: list[dict], path: Path) -> None:
    """Top-1 success against the number of touches, baseline vs learned (Table 4.5), to
    ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.8, 3.6))
    for rater, label, style in (
        ("baseline", "ε > 0 (baseline)", "o-"),
        ("learned", "learned", "s-"),
    ):
        pts = [(r["touches"], r[rater]["top1_success"]) for r in rows]
        pts = [(k, 100 * v) for k, v in pts if v is not None]
        ax.plot([k for k, _ in pts], [v for _, v in pts], style, label=label)
    ax.set_xlabel("S2 touches")
    ax.set_ylabel("top-1 success, % (mean of objects)")
    ax.set_ylim(0, 105)
    n = max((r["scenes"] for r in rows), default=0)
    ax.set_title(f"top-rated grasp vs touches (≤ {n} scenes per count)", fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot(summary: dict, path: Path) -> None:
    """Failure rate per object, baseline vs learned (like Fig 4.7), to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(summary["per_object"]) + ["mean"]
    rows = list(summary["per_object"].values()) + [summary["mean_of_objects"]]
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(max(6, 0.7 * len(names) + 2), 4.5))
    raters = (("baseline", "baseline (ε > 0)"), ("learned", "learned (P_G > 0.95)"))
    for i, (rater, label) in enumerate(raters):
        xs = x + (i - 0.5) * 0.38
        vals = [r[rater]["failure_rate"] for r in rows]
        ax.bar(xs, [0 if v is None else 100 * v for v in vals], 0.38, label=label)
        for xi, v, r in zip(xs, vals, rows, strict=True):
            n = r[rater]["selected"]
            text = "none" if v is None else f"{n:.0f}"
            ax.text(
                xi,
                1 if v is None else 100 * v + 1,
                text,
                ha="center",
                fontsize=6,
                rotation=90,
                va="bottom",
            )
    ax.set_xticks(x, [n.split("/")[-1] for n in names], rotation=45, ha="right", fontsize=8)
    ax.set_ylabel("failure rate, % (P(FC) ≤ 0.8)")
    ax.set_ylim(0, 110)
    ax.set_title("selected grasps that fail, per test object", fontsize=9)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _fmt(v, pct=True) -> str:
    if v is None:
        return "—"
    return f"{100 * v:.0f} %" if pct else f"{v:.2f}"


def print_table(summary: dict) -> None:
    print(
        "| object | scenes | cand. | truly good | failure ε / learned | selected ε / learned "
        "| top-1 ε / learned | top-1 P(FC) ε / learned | AUC ε / learned | AP ε / learned |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    rows = dict(summary["per_object"], **{"**mean of objects**": summary["mean_of_objects"]})
    for name, r in rows.items():
        b, lr = r["baseline"], r["learned"]
        sel = " / ".join(
            f"{x['selected']:.0f} ({_fmt(x['fraction_selected'])})"
            if x["selected"] is not None
            else "—"
            for x in (b, lr)
        )
        print(
            f"| {name.split('/')[-1]} | {r['scenes']} | {r['candidates']} | "
            f"{_fmt(r['fraction_truly_good'])} | {_fmt(b['failure_rate'])} / "
            f"{_fmt(lr['failure_rate'])} | {sel} | {_fmt(b['top1_success'])} / "
            f"{_fmt(lr['top1_success'])} | {_fmt(b['top1_mean_pfc'], False)} / "
            f"{_fmt(lr['top1_mean_pfc'], False)} | {_fmt(b['roc_auc'], False)} / "
            f"{_fmt(lr['roc_auc'], False)} | {_fmt(b['average_precision'], False)} / "
            f"{_fmt(lr['average_precision'], False)} |"
        )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--json", type=cli.output_file(make_parents=True), required=True)
    p.add_argument("--quick", action="store_true", help="1 orientation × 200 candidates")
    p.add_argument(
        "--objects",
        nargs="+",
        default=None,
        help="library names, mesh files or sets (test, training, primitives)",
    )
    p.add_argument("--orientations", type=cli.positive_int, default=None, help="5 (quick: 1)")
    p.add_argument("--num_candidates", type=cli.positive_int, default=None, help="800 (200)")
    p.add_argument("--max_touches", type=cli.nonnegative_int, default=5, help="S2: 0…this")
    p.add_argument(
        "--touch_sweep",
        action="store_true",
        help="Table 4.5: each orientation with exactly 0…max_touches touches",
    )
    p.add_argument("--workers", type=cli.nonnegative_int, default=2, help="Ray actors (0: none)")
    p.add_argument("--seed", type=cli.nonnegative_int, default=0)
    p.add_argument("--weights", default=None, help="network weights (default: the shipped)")
    p.add_argument("--resume", action="store_true", help="continue <json>.jsonl")
    p.add_argument("--no_progress", action="store_true")
    cli.add_debug_argument(p)
    cli.add_standard_arguments(p, objects, keywords=tuple(objects.OBJECT_SETS))
    args = p.parse_args(argv)
    try:
        names = objects.resolve_object_names(args.objects or ["test"])
    except (ValueError, FileNotFoundError) as err:
        p.error(f"--objects: {err}")
    if args.weights is not None and not Path(args.weights).is_file():
        p.error(f"--weights: file not found: {args.weights!r}")
    n_orient = args.orientations or (1 if args.quick else 5)
    n_cand = args.num_candidates or (200 if args.quick else 800)
    tasks = [
        MetricEvalTask(
            object=n,
            orientation=k,
            seed=args.seed,
            num_candidates=n_cand,
            max_touches=args.max_touches,
            touches=t,
        )
        for n in names
        for k in range(n_orient)
        for t in (range(args.max_touches + 1) if args.touch_sweep else [None])
    ]
    jsonl = args.json.with_suffix(".jsonl")
    cli.check_resume(p, jsonl, tasks, dict(weights=args.weights), resume=args.resume)
    t0 = time.perf_counter()
    records = run_tasks(
        tasks,
        "vhdrake.experiments.grasp_metric_eval:GraspMetricEvalWorker",
        jsonl,
        worker_kwargs=dict(weights=args.weights),
        resume=args.resume,
        num_workers=args.workers,
        desc="scenes",
        progress=not args.no_progress,
    )
    wall = time.perf_counter() - t0
    order = {task_key(t): i for i, t in enumerate(tasks)}  # task order, not finishing order
    records = sorted((r for r in records if r["key"] in order), key=lambda r: order[r["key"]])
    results = [r["result"] for r in records if "result" in r]
    errors = [dict(task=r["task"], error=r["error"]) for r in records if "error" in r]
    same = all(len(r["p_g"]) == len(r["epsilon"]) == len(r["pfc"]) for r in results)
    summary = summarise(results, names)
    if args.touch_sweep:
        summary["touch_table"] = touch_table(results, names, args.max_touches)
    out = dict(
        config=dict(
            objects=names,
            orientations=n_orient,
            num_candidates=n_cand,
            max_touches=args.max_touches,
            touch_sweep=args.touch_sweep,
            n_samples=16,
            pfc_threshold=THRESHOLD_PFC,
            selection={r: f"{k} > {v}" for r, (k, v) in SELECT.items()},
            workers=args.workers,
            seed=args.seed,
            quick=args.quick,
            resumed=args.resume,  # wall_s then counts only what this run computed
            weights=args.weights or "shipped",
            wall_s=wall,
        ),
        same_candidates=same,
        errors=errors,
        **summary,
        scenes=results,
    )
    cli.write_text_atomic(args.json, json.dumps(out, indent=1))
    plot(summary, Path(f"{args.json}.png"))
    plot_pr(summary["pr_curves"], Path(f"{args.json}.pr.png"))
    print_table(summary)
    if args.touch_sweep:
        plot_touch_table(summary["touch_table"], Path(f"{args.json}.touches.png"))
        print_touch_table(summary["touch_table"])
    if errors:
        print(f"{len(errors)} scenes failed; see {args.json}")
    print(f"wrote {args.json}, {args.json}.png and {args.json}.pr.png ({wall:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
