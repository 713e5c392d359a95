"""Generate the training data of the learned grasp metric (issue 12 §1) into ``--out``.

Each scene: one training object (``TRAINING_SET_YCB`` + primitives with random dimensions;
test and robot-validation objects are refused), scale 1 ± 20 %, random yaw on the station
table → S1 (head camera render) → 0–5 S2 touches → fused GPIS with the scene priors (off with
``--no_priors``) → S4 candidates (default 800) → P(FC) on the ground truth with the table
(16 perturbations) and the planner's ε. Stored per scene in ``--out/scenes/scene_<i>.npz``
with the GPIS inputs and a 64³ feature lattice; ``--out/manifest.json`` records the config,
its hash, the package version and the split (``vhdrake.experiments.grasp_data_store``).

Scenes are seeded by ``--seed`` and their index, so ``--resume`` (after any crash or
``kill -9``) regenerates exactly the missing scenes — finished = complete files; corrupt
files are named and regenerated. Runs on Ray actors (``--workers``, ``--address`` joins a
cluster; ``--workers 0``: in-process); each actor is replaced by a fresh process after
``--recycle_every`` scenes, since pydrake never frees a station it built. ``--quick``: 4
scenes × 100 candidates. ``--json``: a summary with scenes/s, labels per CPU-second, the
per-stage time split and the storage.

Example: ``python apps/generate_grasp_data.py --out /tmp/graspdata --scenes 20 --workers 1
--json /tmp/graspdata_summary.json``
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import logging
import os
import sys
import time
from pathlib import Path

import numpy as np

from vhdrake import objects
from vhdrake.core import cli
from vhdrake.experiments import grasp_data_store as store
from vhdrake.experiments.grasp_data import STAGES, GraspDataConfig, scene_task, training_pool
from vhdrake.experiments.runner import run_tasks

logger = logging.getLogger(__name__)
WORKER = "vhdrake.experiments.grasp_data:GraspDataWorker"
FULL_SCENES, FULL_CANDIDATES = 2000, 1_600_000  # the thesis-scale target of issue 12


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--out", type=Path, required=True, help="dataset directory (outside the repo)")
    p.add_argument("--scenes", type=int, default=None, help="scenes 0…N-1 (default 2000; quick 4)")
    p.add_argument("--quick", action="store_true", help="4 scenes × 100 candidates")
    p.add_argument("--num_candidates", type=int, default=None, help="per scene (800; quick 100)")
    p.add_argument("--n_samples", type=int, default=16, help="perturbations per P(FC) label")
    p.add_argument("--max_touches", type=int, default=5, help="S2 touches drawn from 0…N")
    p.add_argument("--lattice", type=int, default=64, help="feature lattice points per axis")
    p.add_argument("--margin", type=float, default=0.15, help="lattice margin, m")
    p.add_argument("--scale_range", type=float, default=0.2, help="scale drawn from 1 ± this")
    p.add_argument("--no_priors", action="store_true", help="thesis GPIS without scene priors")
    p.add_argument("--objects", nargs="+", default=None, help="training objects (default all)")
    p.add_argument("--planner_params", type=str, default=None, help="PlannerParams JSON")
    p.add_argument("--seed", type=int, default=0, help="root seed (≥ 0)")
    p.add_argument("--workers", type=int, default=2, help="Ray actors (0: in-process)")
    p.add_argument("--address", default=None, help="Ray cluster to join, e.g. auto")
    p.add_argument(
        "--recycle_every",
        type=int,
        default=50,
        help="replace each Ray actor by a fresh process after this many scenes (pydrake keeps "
        "every station it built, ~48 MB per scene; in-process runs do not recycle)",
    )
    p.add_argument("--resume", action="store_true", help="continue the dataset in --out")
    p.add_argument("--json", type=Path, default=None, help="write the run summary here")
    p.add_argument("--no_progress", action="store_true", help="no progress bar")
    cli.add_standard_arguments(p, objects, ("training", "primitives"), meshes=False)
    return p


def _config(args, parser) -> GraspDataConfig:
    planner = None
    if args.planner_params is not None:
        try:
            planner = json.loads(args.planner_params)
        except json.JSONDecodeError as err:
            parser.error(f"--planner_params: expected a JSON object ({err})")
        if not isinstance(planner, dict):
            parser.error(f"--planner_params: expected a JSON object, got {args.planner_params}")
    n_cand = args.num_candidates if args.num_candidates is not None else 100 if args.quick else 800
    try:
        names = None if args.objects is None else training_pool(args.objects)
    except ValueError as err:
        parser.error(f"--objects: {err}")
    try:
        return GraspDataConfig(
            root_seed=args.seed,
            num_candidates=n_cand,
            n_samples=args.n_samples,
            max_touches=args.max_touches,
            scale_range=args.scale_range,
            lattice=args.lattice,
            margin=args.margin,
            priors=not args.no_priors,
            objects=names,
            planner=planner,
        )
    except ValueError as err:
        flag = str(err).split(":", 1)[0].replace("root_seed", "seed")
        parser.error(f"--{flag}:{str(err).split(':', 1)[1]}")


def _manifest(config: GraspDataConfig, num_scenes: int, done: dict, state: str) -> dict:
    return dict(
        format="vhdrake grasp data v1 (one .npz per scene; see grasp_data_store)",
        generator_config=config.to_dict(),
        config_hash=config.hash(),
        package_version=importlib.metadata.version("vhdrake"),
        root_seed=config.root_seed,
        split=dict(
            training_pool=list(training_pool(config.objects)),
            held_out_test=list(objects.TEST_SET_YCB),
            held_out_robot_validation={k: v.name for k, v in objects.ROBOT_VALIDATION_SET.items()},
            excluded=sorted(objects.EXCLUDED_YCB),
        ),
        scenes_requested=num_scenes,
        scenes=len(done),
        scenes_failed=sum(1 for m in done.values() if m["status"] != "ok"),
        candidates=sum(m["num_candidates"] for m in done.values()),
        state=state,
        updated=time.strftime("%Y-%m-%dT%H:%M:%S"),
    )


def summarise(records: list[dict], out: Path, wall: float, workers: int) -> dict:
    """Throughput, stage split and storage of the scenes this invocation generated."""
    res = [r["result"] for r in records if "result" in r]
    stage = {k: float(sum(r["time_s"][k] for r in res)) for k in STAGES}
    total = sum(stage.values()) or 1.0
    labels = sum(r["num_candidates"] for r in res)
    cpu = sum(r["cpu_s"] for r in res)
    cpu_labels = sum(r["cpu_labels_s"] for r in res)
    sizes = [store.scene_path(out, r["index"]).stat().st_size for r in res]
    ok = [r for r in res if r["status"] == "ok"]
    bps = float(np.mean(sizes)) if sizes else None
    cand = labels / len(ok) if ok else None
    full = {}
    if ok and cpu > 0:
        scenes_needed = max(FULL_SCENES, FULL_CANDIDATES / cand)
        full = dict(
            scenes=int(np.ceil(scenes_needed)),
            bytes=bps * scenes_needed,
            cpu_h=scenes_needed * cpu / len(res) / 3600,
            hours_on_2_cores=scenes_needed * cpu / len(res) / 3600 / 2,
        )
    return dict(
        scenes=len(res),
        scenes_failed=len(res) - len(ok),
        errors=[
            dict(task=r["task"].get("index"), error=r["error"]) for r in records if "error" in r
        ],
        labels=labels,
        wall_s=wall,
        workers=workers,
        scenes_per_s=len(res) / wall if wall > 0 else None,
        labels_per_s=labels / wall if wall > 0 else None,
        cpu_s=cpu,
        labels_per_cpu_s=labels / cpu if cpu > 0 else None,
        labels_per_cpu_s_label_stage=labels / cpu_labels if cpu_labels > 0 else None,
        stage_s=stage,
        stage_fraction={k: v / total for k, v in stage.items()},
        bytes_per_scene=bps,
        candidates_per_ok_scene=cand,
        extrapolated_full=full,
    )


def main(argv=None) -> dict:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        out = store.check_out_dir(args.out)
    except ValueError as err:
        parser.error(str(err))
    for flag in ("scenes", "num_candidates", "n_samples", "workers", "recycle_every"):
        v = getattr(args, flag)
        if v is not None and v < (0 if flag == "workers" else 1):
            parser.error(
                f"--{flag}: expected an integer ≥ {0 if flag == 'workers' else 1}, got {v}"
            )
    config = _config(args, parser)
    num_scenes = args.scenes if args.scenes is not None else 4 if args.quick else FULL_SCENES
    try:
        old = store.read_manifest(out)
    except ValueError as err:
        parser.error(f"--out: {err}")
    has_scenes = (out / "scenes").is_dir() and any((out / "scenes").iterdir())
    if (old is not None or has_scenes) and not args.resume:
        parser.error(f"--out: {out} already holds a dataset; pass --resume or use an empty folder")
    if old is not None and old["config_hash"] != config.hash():
        was = old.get("generator_config") or {}
        diff = cli.resume_mismatch([was], [config.to_dict()]) or "the same fields"
        parser.error(
            f"--resume: {out} was generated with another config ({diff}; hash "
            f"{old['config_hash']} there, {config.hash()} here)"
        )
    done, bad = store.scan(out, verify=True)
    for path, msg in bad:
        logger.warning("corrupt scene, regenerating: %s", msg)
        path.unlink(missing_ok=True)
    pending = [i for i in range(num_scenes) if i not in done]
    tasks = sorted(
        (scene_task(config, i, out) for i in pending), key=lambda t: (t.object, t.scale, t.index)
    )
    store.write_json_atomic(out / store.MANIFEST, _manifest(config, num_scenes, done, "running"))
    logger.info("%s: %d scenes done, %d to generate", out, len(done), len(tasks))
    log = out / "logs" / f"run-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.jsonl"
    t0 = time.perf_counter()
    records = run_tasks(
        tasks,
        WORKER,
        log,
        num_workers=args.workers,
        address=args.address,
        desc="scenes",
        progress=not args.no_progress,
        recycle_every=args.recycle_every,
    )
    wall = time.perf_counter() - t0
    done, bad = store.scan(out, verify=False)
    complete = all(i in done for i in range(num_scenes)) and not bad
    manifest = _manifest(config, num_scenes, done, "complete" if complete else "incomplete")
    store.write_json_atomic(out / store.MANIFEST, manifest)
    summary = dict(
        out=str(out),
        config_hash=config.hash(),
        dataset=dict(scenes=manifest["scenes"], candidates=manifest["candidates"]),
        **summarise(records, out, wall, args.workers),
    )
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(summary, indent=1))
    s = summary
    print(
        f"{s['scenes']} scenes ({s['scenes_failed']} without candidates, {len(s['errors'])} "
        f"errors), {s['labels']} labels in {wall:.0f} s; "
        f"{s['labels_per_cpu_s'] or 0:.1f} labels/CPU-s; dataset {manifest['scenes']} scenes, "
        f"{manifest['candidates']} candidates ({manifest['state']})"
    )
    for err in s["errors"]:
        logger.error("scene %s failed: %s", err["task"], err["error"])
    return summary


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
