"""Train the learned grasp metric (issue 12 §3) on a generated dataset (``--data``).

Reads the finished scenes of ``--data`` (``apps/generate_grasp_data.py``; corrupt scenes are
named and skipped, the folder is only read), holds out whole objects for validation
(``--val_fraction`` of the samples, seeded), and trains the network of
``vhdrake.learning.network`` with BCE on the soft P(FC) labels (Adam, ``--lr``), the
grasp-aligned grids computed per batch from the scene lattices; ``--outputs pfc pfc_env``
adds a second head that learns P(FC_env) beside P(FC) (the loss is the mean of both BCEs).
Writes into ``--out``:
``checkpoint.pt`` (atomic, every ``--checkpoint_every`` steps and every epoch; ``--resume``
continues exactly), ``grasp_metric.pt`` (the final weights, the format
``LearnedRater.load`` reads; copy it to ``models/grasp_metric/`` to ship it),
``training_curves.png`` (loss and validation precision) and ``summary.json`` (also
``--json``).

``--validate_features N``: before training, compare lattice features with exact ones (the GPIS
rebuilt from each scene's stored inputs, exact nearest-point distances) on N random grasps and
put max/mean errors into the summary (``--validate_only`` stops after that).
``--bench_rater WEIGHTS``: instead of training, time ``LearnedRater`` (lattice; features + net
for 800 and 100 candidates) on the first validation scene.

Example: ``python apps/train_grasp_metric.py --data ~/.cache/vhdrake/grasp_data/v1 --out
/tmp/grasp_metric_run --epochs 4 --max_minutes 25 --json /tmp/grasp_metric_run/summary.json``
"""

from __future__ import annotations

import argparse
import json
import logging
import shlex
import sys
import time
from pathlib import Path

import numpy as np
import torch

from vhdrake.core import cli
from vhdrake.experiments import grasp_data_store as store
from vhdrake.learning.dataset import GraspDataset, validate_lattice_features
from vhdrake.learning.network import OUTPUTS, NetworkConfig
from vhdrake.learning.training import TrainConfig, train

logger = logging.getLogger(__name__)
DEFAULT_DATA = Path("~/.cache/vhdrake/grasp_data/v1")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--data", type=Path, default=DEFAULT_DATA, help="dataset directory")
    p.add_argument("--out", type=Path, required=True, help="run directory (checkpoints, curves)")
    p.add_argument("--epochs", type=int, default=4, help="passes over the training samples")
    p.add_argument("--batch_size", type=int, default=64, help="samples per step")
    p.add_argument("--lr", type=float, default=1e-4, help="Adam learning rate")
    p.add_argument("--seed", type=int, default=0, help="weights, dropout, order and split")
    p.add_argument("--val_fraction", type=float, default=0.2, help="held-out samples (objects)")
    p.add_argument(
        "--outputs",
        nargs="+",
        choices=OUTPUTS,
        default=["pfc"],
        help="the labels the network learns, P(FC) first (pfc pfc_env: a P(FC_env) head too)",
    )
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument(
        "--precision",
        choices=("auto", "bf16", "fp32"),
        default="auto",
        help="bf16 autocast or float32 (auto: bf16 where the CPU has it "
        "natively, AVX-512 BF16 / AMX)",
    )
    p.add_argument(
        "--no_prefetch",
        action="store_true",
        help="compute each batch's features in the training thread (default: the next batch's "
        "in a background thread, on a second core)",
    )
    p.add_argument("--checkpoint_every", type=int, default=2000, help="steps per checkpoint")
    p.add_argument("--val_every", type=int, default=500, help="steps per subset validation")
    p.add_argument("--val_subset", type=int, default=2048, help="rows of the subset validation")
    p.add_argument("--no_epoch_val", action="store_true", help="full validation at the end only")
    p.add_argument(
        "--subset_val_at_stop",
        action="store_true",
        help="an early stop (--max_minutes, --max_steps) validates the subset only; the full "
        "validation runs when the training ends (for a training spread over many calls)",
    )
    p.add_argument("--max_steps", type=int, default=None, help="stop after N steps in all")
    p.add_argument("--max_minutes", type=float, default=None, help="stop after this wall time")
    p.add_argument("--max_scenes", type=int, default=None, help="use the first N scenes only")
    p.add_argument("--resume", action="store_true", help="continue from --out/checkpoint.pt")
    p.add_argument("--validate_features", type=int, default=0, help="check features on N grasps")
    p.add_argument("--validate_only", action="store_true", help="stop after the feature check")
    p.add_argument("--bench_rater", type=Path, default=None, help="time LearnedRater (weights)")
    p.add_argument("--json", type=Path, default=None, help="also write the summary here")
    p.add_argument("--no_progress", action="store_true", help="no progress bar")
    cli.add_standard_arguments(p)
    return p


def plot_curves(history: dict, path: Path) -> Path:
    """Training/validation loss and validation precision/recall/AUC against the step."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4))
    tr = history["train"]
    two = bool(history["val"]) and "pfc_env_bce" in history["val"][-1]  # a P(FC_env) head too
    if tr:
        name = "train BCE (mean of both heads)" if two else "train BCE"
        ax0.plot([h["step"] for h in tr], [h["loss"] for h in tr], lw=0.8, label=name)
    for full, style, name in ((False, ".", "val BCE (subset)"), (True, "o-", "val BCE (all)")):
        v = [h for h in history["val"] if h["full"] == full]
        if v:
            ax0.plot([h["step"] for h in v], [h["bce"] for h in v], style, label=name)
            if two:
                steps, bce = [h["step"] for h in v], [h["pfc_env_bce"] for h in v]
                ax0.plot(steps, bce, "x" if not full else "x-", label=f"{name}, P(FC_env) head")
    ax0.set(xlabel="step", ylabel="BCE (soft labels)", title="loss")
    ax0.legend()
    v = history["val"]
    steps = [h["step"] for h in v]
    for key, label in (
        (("at_0.95", "precision"), "precision @ P_G>0.95"),
        (("at_0.5", "precision"), "precision @ P_G>0.5"),
        (("at_0.5", "recall"), "recall @ P_G>0.5"),
        (("auc",), "ROC AUC"),
    ):
        ys = [h[key[0]][key[1]] if len(key) == 2 else h[key[0]] for h in v]
        ax1.plot(steps, ys, ".-", label=label)
    if v and "pfc_env_auc" in v[-1]:
        ax1.plot(steps, [h["pfc_env_auc"] for h in v], "x-", label="ROC AUC, P(FC_env) head")
    if v:
        ax1.axhline(v[-1]["success_rate"], color="grey", ls=":", label="success base rate")
    ax1.set(xlabel="step", ylabel="validation", title="success = P(FC) > 0.8", ylim=(0, 1.02))
    ax1.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def bench_rater(weights: Path, ds: GraspDataset, rows: np.ndarray, threads: int) -> dict:
    """Wall times (s) of :class:`LearnedRater` on the scene of ``rows[0]`` (its GPIS rebuilt
    from the stored inputs): the lattice once, then features + net for all of the scene's
    candidates (tiled to 800 if fewer) and for the first 100, best of 3 each."""
    from vhdrake.grasping.candidates import GraspCandidate
    from vhdrake.grasping.sdf import mesh_centre
    from vhdrake.learning.dataset import scene_estimate
    from vhdrake.learning.rater import LearnedRater

    k = int(ds.scene[rows[0]])
    est, _ = scene_estimate(ds.paths[k], store.read_scene)
    scene_rows = np.flatnonzero(ds.scene == k)
    scene_rows = np.resize(scene_rows, max(800, len(scene_rows)))[:800]
    cands = []
    for r in scene_rows:
        X = np.eye(4)
        X[:3, :] = ds.pose_W[r]
        cands.append(
            GraspCandidate(
                X_WT=X, X_OT=X, approach_W=X[:3, 2], preshape="stored",
                preshape_tendon=ds.preshape[r].astype(float), preshape_theta=np.zeros(14),
                theta=np.zeros(14), planner="surface", epsilon=float(ds.epsilon[r]),
                force_closure=False, num_contacts=0,
            )
        )  # fmt: skip
    rater = LearnedRater.load(weights, threads=threads)
    t0 = time.perf_counter()
    lat = rater.lattice(est)
    out: dict = dict(scene=ds.paths[k].name, threads=threads, lattice_s=time.perf_counter() - t0)
    centre = mesh_centre(est.mesh)
    for n in (800, 100):
        best = None
        for _ in range(3):
            rater.rate_lattice(lat, centre, cands[:n])
            t = rater.last_timing
            if best is None or t["features"] + t["net"] < best["features"] + best["net"]:
                best = dict(t)
        out[f"n{n}"] = dict(
            features_s=best["features"], net_s=best["net"], total_s=best["features"] + best["net"]
        )
    scores = rater(est, cands)
    out["full_call_s"] = dict(rater.last_timing)
    out["scores_finite"] = bool(np.all(np.isfinite(scores)))
    return out


def _no_nan(x):
    """``x`` with NaN floats (e.g. precision when nothing is selected) as None (JSON null)."""
    if isinstance(x, dict):
        return {k: _no_nan(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_no_nan(v) for v in x]
    if isinstance(x, float | np.floating) and not np.isfinite(x):
        return None
    return x


def main(argv=None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        config = TrainConfig(
            epochs=args.epochs,
            batch_size=args.batch_size,
            lr=args.lr,
            seed=args.seed,
            bf16=None if args.precision == "auto" else args.precision == "bf16",
            threads=args.threads,
            checkpoint_every=args.checkpoint_every,
            val_every=args.val_every,
            val_subset=args.val_subset,
            epoch_val=not args.no_epoch_val,
            stop_val="subset" if args.subset_val_at_stop else "full",
            max_steps=args.max_steps,
            max_minutes=args.max_minutes,
            prefetch=not args.no_prefetch,
        )
    except ValueError as err:
        parser.error(f"--{err}")
    torch.set_num_threads(args.threads)
    t0 = time.perf_counter()
    try:
        ds = GraspDataset.load(args.data, reader=store.read_scene, max_scenes=args.max_scenes)
        split = ds.split(args.val_fraction, args.seed)
    except ValueError as err:
        parser.error(f"--data: {err}")
    for name, msg in ds.corrupt:
        logger.warning("skipped corrupt scene %s: %s", name, msg)
    manifest = store.read_manifest(args.data) or {}
    summary: dict = dict(
        command=" ".join(shlex.quote(a) for a in [Path(sys.argv[0]).name, *sys.argv[1:]]),
        dataset=dict(
            ds.summary(),
            config_hash=manifest.get("config_hash"),
            generator_config=manifest.get("generator_config"),
            package_version=manifest.get("package_version"),
        ),
        split=split.summary(),
        load_s=time.perf_counter() - t0,
    )
    print(
        f"{args.data}: {len(ds.scene_ids)} scenes, {len(ds)} samples, "
        f"{len(set(ds.objects))} objects; train {len(split.train)} ({len(split.train_objects)} "
        f"objects), val {len(split.val)} ({len(split.val_objects)} objects)"
    )
    if args.validate_features:
        summary["feature_validation"] = validate_lattice_features(
            ds, store.read_scene, args.validate_features, seed=args.seed
        )
        print(json.dumps(summary["feature_validation"], indent=1))
    if args.bench_rater is not None:
        rows = split.val if len(split.val) else split.train
        summary["rater_timing"] = bench_rater(args.bench_rater, ds, rows, args.threads)
        print(json.dumps(summary["rater_timing"], indent=1))
    if not (args.validate_only or args.bench_rater is not None):
        try:
            network = NetworkConfig(grid_size=ds.params.size, outputs=tuple(args.outputs))
        except ValueError as err:
            parser.error(f"--outputs: {err}")
        _, result = train(
            ds,
            split,
            args.out,
            config,
            network=network,
            resume=args.resume,
            progress=not args.no_progress,
        )
        summary.update(result)
        png = plot_curves(result["history"], args.out / "training_curves.png")
        summary["curves_png"] = str(png)
        val = result["val"] or {}
        print(
            f"{result['steps']} steps ({result['stopped']}), {result['samples_per_s']:.0f} "
            f"samples/s; val BCE {val.get('bce', np.nan):.4f}, AUC {val.get('auc', np.nan):.3f}, "
            f"precision@0.95 {val.get('at_0.95', {}).get('precision', np.nan):.3f}"
            + (f"; P(FC_env) head AUC {val['pfc_env_auc']:.3f}" if "pfc_env_auc" in val else "")
        )
    text = json.dumps(_no_nan(summary), indent=1, default=float, allow_nan=False)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "summary.json").write_text(text)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
