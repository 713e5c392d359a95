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

Example: ``python apps/bench_reach.py --json results/bench_reach.json`` (``--quick``: 2
objects × 4 poses).
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from tqdm import tqdm

from vhdrake import objects
from vhdrake.control.grasp_trajectory import COORDINATED_KEY_POINTS, grasp_trajectory_at
from vhdrake.control.reach import RightArmReach, backed_off, pose_error
from vhdrake.core import cli
from vhdrake.grasping.candidates import PlannerParams, plan_candidates
from vhdrake.grasping.support import SupportPlane
from vhdrake.robot.fingertips import middle_fingertip
from vhdrake.station import SCENARIO_DIR, MakeVhStation, load_scenario
from vhdrake.station.build import fix_station_inputs
from vhdrake.station.grasp_pipeline import set_grasp_object
from vhdrake.systems.supervisors.grasp_supervisor_params import GraspSupervisorParams

CONTROLLERS = {"handoff": 0.01, "stall": None}  # CartesianGains.limit_margin, rad
POSITION_TOL, ANGLE_TOL = 0.005, 0.05  # m, rad: "reached"
QUICK_OBJECTS = ("multimeter", "aluminum_profile")


def reach_poses(scenario, n: int, seed: int) -> tuple[list, list]:
    """Up to ``n`` (pre-grasp pose, pre-shape) of top grasps on the scenario's object that
    the right arm's IK reaches, in planning order."""
    station = MakeVhStation(scenario)
    plant = station.plant()
    pctx = plant.CreateDefaultContext()
    X_WO = plant.EvalBodyPoseInWorld(pctx, station.info.object_body).GetAsMatrix4()
    mesh = station.info.object_model.mesh.copy()
    mesh.apply_transform(X_WO)
    top = scenario.table.top_height
    cands = plan_candidates(
        mesh, PlannerParams(num_candidates=200), rng=seed, support=SupportPlane.table(top)
    )
    params = GraspSupervisorParams()
    reach = RightArmReach(
        scenario.robot, middle_fingertip(plant, station.scene_graph()), table_z=top
    )
    poses, shapes = [], []
    for c in cands:
        if -c.X_WT[2, 2] < np.cos(np.radians(params.top_angle)):
            continue
        start = grasp_trajectory_at(COORDINATED_KEY_POINTS, RigidTransform(c.X_WT), 0.0).X_WD
        X_pre = backed_off(start, params.pregrasp_distance)
        if reach.solve_tcp(X_pre) is None:
            continue
        poses.append(X_pre)
        shapes.append(tuple(float(x) for x in c.preshape_tendon))
        if len(poses) >= n:
            break
    return poses, shapes


def run(args) -> dict:
    base = load_scenario(SCENARIO_DIR / "grasp.yaml")
    base.camera.enabled = False
    jobs = []
    for name in args.objects:
        s = copy.deepcopy(base)
        set_grasp_object(s, name)
        jobs.append((name, s))
    records, t0 = [], time.perf_counter()
    prepared = [(name, s, *reach_poses(s, args.poses, args.seed)) for name, s in jobs]
    total = sum(len(p[2]) for p in prepared) * len(CONTROLLERS)
    bar = tqdm(total=total, desc="poses", disable=args.no_progress)
    for name, s, poses, shapes in prepared:
        for ctrl, margin in CONTROLLERS.items():
            sc = copy.deepcopy(s)
            sc.controller.limit_margin = margin
            station = MakeVhStation(sc)
            sim = Simulator(station)
            pctx_of = station.plant().GetMyContextFromRoot
            for k, (X_pre, shape) in enumerate(zip(poses, shapes, strict=True)):
                ctx = station.CreateDefaultContext()
                sim.reset_context(ctx)
                fix_station_inputs(station, ctx, X_WG_desired=X_pre, preshape=shape)
                sim.Initialize()
                sim.AdvanceTo(args.settle)
                X = station.info.tcp_frame.CalcPoseInWorld(pctx_of(ctx))
                off, turn = pose_error(X, X_pre)
                records.append(
                    dict(object=name, controller=ctrl, pose=k, error_m=off, error_rad=turn)
                )
                bar.update(1)
    bar.close()
    summary = {}
    for ctrl in CONTROLLERS:
        rows = [r for r in records if r["controller"] == ctrl]
        per = {}
        for name in args.objects:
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
    return dict(
        config=dict(
            objects=list(args.objects),
            poses_per_object=args.poses,
            settle_s=args.settle,
            seed=args.seed,
            quick=args.quick,
            tolerance=dict(position_m=POSITION_TOL, angle_rad=ANGLE_TOL),
            wall_s=time.perf_counter() - t0,
        ),
        controllers=summary,
        runs=records,
    )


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
    p.add_argument("--no_progress", action="store_true")
    cli.add_debug_argument(p)
    cli.add_standard_arguments(p, objects, ("validation", *cli.LIBRARY_GROUPS))
    args = p.parse_args(argv)
    if args.objects is None:
        args.objects = list(QUICK_OBJECTS if args.quick else objects.ROBOT_VALIDATION_SET)
    if args.poses is None:
        args.poses = 4 if args.quick else 8
    out = run(args)
    cli.write_text_atomic(args.json, json.dumps(out, indent=1))
    print("| controller | poses | reached (5 mm, 0.05 rad) | median error |")
    print("|---|---|---|---|")
    for ctrl, s in out["controllers"].items():
        med = s["median_error_m"]
        print(
            f"| {ctrl} | {s['poses']} | {100 * (s['reached'] or 0):.0f} % | "
            f"{'—' if med is None else f'{1000 * med:.1f} mm'} |"
        )
    print(f"wrote {args.json} ({out['config']['wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
