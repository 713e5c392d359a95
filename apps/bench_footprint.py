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

Example: ``python apps/bench_footprint.py --json results/bench_footprint_training.json``
(``--quick``: 2 objects, a 2 × 2 grid).
"""

from __future__ import annotations

import argparse
import copy
import itertools
import json
import sys
import time

import numpy as np
from tqdm import tqdm

from vhdrake import objects
from vhdrake.control.grasp_trajectory import (
    COORDINATED_KEY_POINTS,
    NAIVE_KEY_POINTS,
    GraspKeyPoints,
)
from vhdrake.core import cli
from vhdrake.experiments.execution_worker import placement, resolve_grasp_objects
from vhdrake.grasping.candidates import PlannerParams
from vhdrake.grasping.footprint import FootprintParams, mesh_footprint_poses
from vhdrake.grasping.hand import HandModel
from vhdrake.grasping.quality import force_closure_labels
from vhdrake.grasping.sdf import MeshSdf
from vhdrake.grasping.support import SupportPlane
from vhdrake.learning.metrics import roc_auc
from vhdrake.station import SCENARIO_DIR, load_scenario
from vhdrake.station.grasp_execution import GraspExecution
from vhdrake.station.grasp_pipeline import set_grasp_object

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
DESCENT = 0.05  # m, the "descend" closing's last stretch to the grasp pose
KEY_POINTS = {
    # the pipeline's way (DESCEND, then GRASP): the last DESCENT m down to the pose in 1 s,
    # then the naive close; the others start at the pose
    "descend": GraspKeyPoints(
        times=(0.0, 1.0, 1.05, 2.5),
        finger=(0.0, 0.0, 1.0, 1.0),
        thumb=(0.0, 0.0, 1.0, 1.0),
        advance=(0.0, DESCENT, DESCENT, DESCENT),
        pitch=(0.0, 0.0, 0.0, 0.0),
    ),
    "naive": NAIVE_KEY_POINTS,
    "coordinated": COORDINATED_KEY_POINTS,
}
GOOD_PFC = 0.8  # "truly good" label
PRESHAPES = PlannerParams().preshapes  # name -> (finger, thumb) tendon fractions


def _execute_grid(name: str, args, hand: HandModel, bar) -> list[dict]:
    """Every (placement, reach, depth, min height, pre-shape) of one object, executed; one
    record each."""
    base = load_scenario(SCENARIO_DIR / "grasp.yaml")
    s = copy.deepcopy(base)
    set_grasp_object(s, name)
    ex = GraspExecution(s, key_points=KEY_POINTS[args.close])
    model, top = ex.station.info.object_model, s.table.top_height
    sdf = MeshSdf.from_mesh(model.mesh)
    out = []
    for k in range(args.placements):
        place = placement(args.seed, k, base.object.xy)
        X_WO = objects.resting_pose(
            model, x=place.xy[0], y=place.xy[1], z_surface=top, yaw=np.radians(place.yaw_deg)
        )
        mesh = model.mesh.copy()
        mesh.apply_transform(X_WO.GetAsMatrix4())
        table = SupportPlane.table(top)
        X_OW = np.linalg.inv(X_WO.GetAsMatrix4())
        for reach, depth, low, shape in itertools.product(
            args.reach, args.depth, args.min_height, args.preshape
        ):
            rec = dict(
                object=name, placement=k, reach=reach, depth=depth, min_height=low, preshape=shape
            )
            pre = PRESHAPES[shape]
            fp = FootprintParams(
                reach=reach, depth=depth, min_height=low, along=(0.0,), yaws_deg=(0.0,)
            )
            poses = mesh_footprint_poses(mesh, table, fp)
            chosen = next(((X, q) for X in poses if (q := ex.arm_positions(X)) is not None), None)
            if chosen is None:
                rec.update(status="no pose" if len(poses) == 0 else "unreachable")
                out.append(rec)
                bar.update(1)
                continue
            X, q = chosen
            pfc, env = force_closure_labels(
                hand,
                sdf,
                (X_OW @ X)[None],
                16,
                rng=np.random.default_rng([args.seed, k, round(1e3 * reach), round(1e3 * depth)]),
                preshape=pre,
                support=table.in_frame(X_WO.GetAsMatrix4()),
            )
            r = ex.run(X, pre, X_WO=X_WO, q_arm=q)
            rec.update(
                status="executed",
                tcp_height_m=float(X[2, 3] - top),
                lifted=bool(r.lifted),
                failure=r.failure,
                rise_m=r.rise_m,
                reach_error_m=r.reach_error_m,
                pfc=float(pfc[0]),
                pfc_env=float(env[0]),
                contacts=sorted(r.contacts),
                wall_s=r.wall_s,
            )
            out.append(rec)
            bar.update(1)
    return out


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
    p.add_argument("--no_progress", action="store_true")
    cli.add_debug_argument(p)
    cli.add_standard_arguments(
        p,
        objects,
        ("validation", *cli.LIBRARY_GROUPS),
        keywords=("validation", *objects.OBJECT_SETS),
    )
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
    t0 = time.perf_counter()
    hand = HandModel.armar6_right()
    n = len(args.objects) * args.placements * len(args.reach) * len(args.depth)
    n *= len(args.min_height) * len(args.preshape)
    bar = tqdm(total=n, desc="grasps", disable=args.no_progress)
    records = []
    for name in args.objects:
        records += _execute_grid(name, args, hand, bar)
    bar.close()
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
            quick=args.quick,
            wall_s=time.perf_counter() - t0,
        ),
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
    print(f"wrote {args.json} ({out['config']['wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
