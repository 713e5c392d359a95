"""Benchmark: visuo-haptic fusion (thesis §4.2.3) — surface RMSE with 0, 1, 3 and 5 touches.

Each object of the thesis test set (12 YCB objects, Fig 4.5) rests on the station's table.
The head camera renders it, the S1 pipeline extracts about 100 points with normals, and one
GPIS fuses them with touches on the unseen back: S2's next-best-touch planner (the rating of
chapter 3, default IGEF, initialised with the visual points;
``vhdrake.exploration.visuo_haptic``) picks each target and the touch runs geometrically
against the ground truth (fingertip sphere r = 5 mm, straight along the target's inward
estimated normal). Reported: symmetric surface RMSE of the estimate against the ground-truth
mesh after 0, 1, 3 and 5 touches (when S2 stops early — no unseen surface left 2 cm away from
every observation, or 20 attempts used up — the last estimate stands for the remaining counts),
the touches made and the attempts that missed their target by more than 2 cm or found nothing
new. ``--support_plane`` adds what the thesis's GPIS does not use: the object rests on the
table, so the estimate is cut at the table's plane; ``--support_free`` / ``--support_contacts``
add the rest of the support prior (outside evidence below the plane, contacts on it under the
seen footprint, ``GpisParams``); ``--free_space`` adds the camera's free space as outside
evidence (``DepthView.free_evidence``: points on the depth pixels' rays in front of what they
hit). ``--target_points`` keeps more of the depth image (S1's down-sampling target) and
``--method voxel`` averages it back to ``--max_visual`` points for the GPIS; ``--symmetry``
adds mirrored points (a vertical mirror plane). ``--priors`` is the chosen combination (with
the symmetry; ``--no_symmetry`` drops it). The camera looks from the sensing pose (the torso
raised, ``vhdrake.station.grasp_scene.SENSING_JOINTS``; ``--torso`` sets the torso joint, m,
−0.3 is the nominal posture). ``--objects`` takes library names or mesh files.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time

import numpy as np
import trimesh

from vhdrake import objects
from vhdrake.core import cli
from vhdrake.core.contact import contacts_to_arrays
from vhdrake.experiments.metrics import surface_error
from vhdrake.exploration import STRATEGIES
from vhdrake.exploration.visuo_haptic import TouchPlanParams, explore_geometric
from vhdrake.perception.object_cloud import PerceptionParams
from vhdrake.robot.armar6 import TORSO_LIMITS
from vhdrake.station.grasp_scene import (
    PRIORS_RADIUS_MIN,
    SENSING_JOINTS,
    SENSING_XY,
    free_space_evidence,
    look_at,
    prior_gpis,
)
from vhdrake.surface.estimate import GPIS_METHODS, GpisParams, estimate_surface
from vhdrake.surface.priors import symmetry_completion

TOUCH_COUNTS = (0, 1, 3, 5)


def free_space(cloud, points, table_z: float, args) -> dict:
    """Keyword arguments of estimate_surface with the camera's free space near ``points``."""
    if not args.free_space:
        return {}
    return free_space_evidence(
        cloud.view,
        points,
        table_z,
        stride=args.free_stride,
        voxel=args.free_voxel,
        scale=args.free_scale,
        ball=args.free_ball,
        cap=args.free_cap,
    )


def sensing_joints(args) -> dict:
    """The head pose's joints over the nominal posture: SENSING_JOINTS, or ``--torso``."""
    joints = dict(SENSING_JOINTS)
    if args is not None and args.torso is not None:
        joints["TorsoJoint"] = args.torso
    return joints


def run_object(
    name: str,
    params: GpisParams,
    max_touches: int,
    support_plane: bool,
    strategy: str,
    args=None,
) -> dict:
    t0 = time.perf_counter()
    perception = None
    if args:
        merge = args.merge_distance if args.merge_distance >= 0 else None
        perception = PerceptionParams(target_points=args.target_points, merge_distance=merge)
    joints = sensing_joints(args)
    cloud, X_WO, table_z = look_at(name, SENSING_XY, perception=perception, joint_positions=joints)
    pts, nrm = cloud.points, cloud.normals
    if args and args.symmetry and cloud.status == "ok":  # mirrored points join the visual ones
        free = (lambda q: cloud.view.seen_free(q, 0.005)) if cloud.view is not None else None
        sp, sn, _ = symmetry_completion(
            pts,
            nrm,
            free,
            penalty=args.sym_penalty,
            viewpoint=cloud.viewpoint,
            max_view_angle_deg=args.sym_angle,
        )
        sp_ok = sp[:, 2] > table_z + 0.003
        pts, nrm = np.vstack([pts, sp[sp_ok]]), np.vstack([nrm, sn[sp_ok]])
    obj = objects.load(name, collision="convex_hull")
    truth_W = trimesh.Trimesh(X_WO.multiply(obj.mesh.vertices.T).T, obj.mesh.faces)
    row = dict(
        object=name,
        visual_points=len(pts),
        perception_status=cloud.status,
        rmse_mm={},
        misses=0,
        contacts=[],
    )
    if cloud.status != "ok":
        return row
    if support_plane:  # the object rests on the table: the estimate is cut at its plane
        params = dataclasses.replace(params, support_z=table_z)
    s2 = explore_geometric(
        obj,
        X_WO,
        pts,
        nrm,
        max_touches,
        params,
        TouchPlanParams(strategy=strategy),
        support_z=table_z,
        viewpoint=cloud.viewpoint,
        rng=np.random.default_rng(0),
        view=cloud.view if args and args.s2_view else None,
        **(free_space(cloud, pts, table_z, args) if args else {}),
    )
    cp, cn = contacts_to_arrays(s2.contacts)
    row["fit_mesh_s"] = {}
    for k in TOUCH_COUNTS:  # when S2 stopped early, the estimate stays as it was
        t1 = time.perf_counter()
        free = free_space(cloud, np.vstack([pts, cp[:k]]), table_z, args) if args else {}
        est = estimate_surface(pts, nrm, cp[:k], cn[:k], params, **free)
        row["fit_mesh_s"][str(k)] = time.perf_counter() - t1
        if k == 0:
            row["free_points"] = len(free.get("free_points", ()))
        if est.mesh is not None:
            row["rmse_mm"][str(k)] = 1e3 * surface_error(est.mesh, truth_W).rmse
    row["touches"] = len(cp)
    row["misses"] = s2.misses
    row["contacts"] = np.hstack([cp, cn]).round(6).tolist()
    row["wall_s"] = time.perf_counter() - t0
    return row


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--json",
        type=cli.output_file(make_parents=True),
        required=True,
        help="where to write results",
    )
    parser.add_argument("--quick", action="store_true", help="3 objects")
    parser.add_argument("--objects", nargs="*", help="object names (default: the test set)")
    parser.add_argument(
        "--support_plane",
        action="store_true",
        help="cut the estimate at the table plane (GpisParams.support_z; not in the thesis)",
    )
    parser.add_argument("--strategy", default="igef", choices=STRATEGIES, help="S2 touch rating")
    parser.add_argument(
        "--priors",
        action="store_true",
        help="the chosen fusion: --support_plane --support_contacts --free_space --symmetry, "
        "R ≥ 0.3 m",
    )
    parser.add_argument(
        "--support_free", action="store_true", help="outside evidence below the table plane"
    )
    parser.add_argument(
        "--support_contacts", action="store_true", help="contacts on the plane under the object"
    )
    parser.add_argument(
        "--free_space", action="store_true", help="the camera's free space as outside evidence"
    )
    parser.add_argument(
        "--s2_view",
        action="store_true",
        help="S2 skips targets the camera saw as empty (explore_geometric's view)",
    )
    parser.add_argument(
        "--symmetry", action="store_true", help="complete by a vertical mirror plane"
    )
    parser.add_argument(
        "--no_symmetry", action="store_true", help="--priors without the mirror plane"
    )
    parser.add_argument(
        "--torso",
        type=float,
        default=None,
        help="TorsoJoint of the sensing pose, m (default SENSING_JOINTS; -0.3: nominal)",
    )
    parser.add_argument(
        "--footprint_height",
        type=float,
        default=None,
        help="GpisParams.support_footprint_height, m",
    )
    parser.add_argument(
        "--sym_penalty", type=cli.nonnegative_float, default=2.0, help="free-space penalty"
    )
    parser.add_argument(
        "--sym_angle", type=cli.finite_float, default=50.0, help="plane normal vs view, deg"
    )
    parser.add_argument(
        "--free_stride", type=cli.positive_int, default=2, help="every n-th depth pixel"
    )
    parser.add_argument(
        "--free_voxel", type=cli.positive_float, default=0.015, help="one free point per m"
    )
    parser.add_argument(
        "--free_scale", type=float, default=1.0, help="free distance = scale × ray offset"
    )
    parser.add_argument(
        "--free_ball", action="store_true", help="free distances: the seen-free ball's radius"
    )
    parser.add_argument("--free_cap", type=float, default=None, help="free distances ≤ this, m")
    parser.add_argument("--noise_free", type=float, default=None, help="GpisParams.noise_free")
    parser.add_argument(
        "--merge_distance",
        type=float,
        default=PerceptionParams().merge_distance,
        help="PerceptionParams.merge_distance, m (negative: off)",
    )
    parser.add_argument(
        "--target_points", type=cli.positive_int, default=100, help="S1 visual points"
    )
    parser.add_argument("--method", default="exact", choices=GPIS_METHODS, help="GPIS method")
    parser.add_argument(
        "--max_visual", type=cli.positive_int, default=400, help="points for --method voxel"
    )
    parser.add_argument(
        "--max_touches", type=cli.nonnegative_int, default=max(TOUCH_COUNTS), help="S2 touches"
    )
    parser.add_argument(
        "--radius_min", type=float, default=None, help="GpisParams.radius_min (thin-plate R), m"
    )
    parser.add_argument(
        "--radius_factor", type=float, default=None, help="GpisParams.radius_factor (R / extent)"
    )
    cli.add_standard_arguments(parser, objects)
    args = parser.parse_args(argv)
    checks = {  # flag: (value, allowed, what is expected); None = flag not given
        "--free_stride": (args.free_stride, args.free_stride >= 1, "an integer ≥ 1"),
        "--target_points": (args.target_points, args.target_points >= 1, "an integer ≥ 1"),
        "--max_visual": (args.max_visual, args.max_visual >= 1, "an integer ≥ 1"),
        "--max_touches": (args.max_touches, args.max_touches >= 0, "an integer ≥ 0"),
    }
    for flag in ("free_voxel", "free_scale", "free_cap", "noise_free", "footprint_height"):
        v = getattr(args, flag)
        checks[f"--{flag}"] = (v, v is None or (math.isfinite(v) and v > 0), "a positive number")
    for flag in ("radius_min", "radius_factor", "sym_penalty", "sym_angle"):
        v = getattr(args, flag)
        checks[f"--{flag}"] = (v, v is None or (math.isfinite(v) and v >= 0), "a number ≥ 0")
    if not math.isfinite(args.merge_distance):
        parser.error(f"--merge_distance: expected a number in m, got {args.merge_distance}")
    for flag, (value, ok, what) in checks.items():
        if not ok:
            parser.error(f"{flag}: expected {what}, got {value}")
    lo, hi = TORSO_LIMITS
    if args.torso is not None and not (math.isfinite(args.torso) and lo <= args.torso <= hi):
        parser.error(f"--torso: expected the torso joint in [{lo}, {hi}] m, got {args.torso}")
    if args.priors:  # tuned on training objects (boxes, cans, fruit, balls; docs/results/fusion.md)
        args.support_plane = args.free_space = True  # + prior_gpis below
        args.symmetry = not args.no_symmetry
    names = args.objects or list(objects.TEST_SET_YCB)
    if args.quick:
        names = names[:3]
    for name in names:  # library name or mesh file: fail before the first scene
        try:
            objects.load(name, collision="convex_hull")
        except (ValueError, FileNotFoundError) as err:
            parser.error(f"--objects: {name!r}: {err}")
    params = GpisParams(
        method=args.method,
        max_visual=args.max_visual,
        support_free=args.support_free,
        support_contacts=args.support_contacts,
        support_footprint_height=args.footprint_height,
    )
    if args.priors:  # the same priors as bench_candidates --priors (station.grasp_scene)
        r_min = PRIORS_RADIUS_MIN if args.radius_min is None else args.radius_min
        params = prior_gpis(params, radius_min=r_min)
    if args.noise_free is not None:
        params = dataclasses.replace(params, noise_free=args.noise_free)
    if args.radius_min is not None:
        params = dataclasses.replace(params, radius_min=args.radius_min)
    if args.radius_factor is not None:
        params = dataclasses.replace(params, radius_factor=args.radius_factor)
    rows = []
    for name in names:
        row = run_object(name, params, args.max_touches, args.support_plane, args.strategy, args)
        print(json.dumps({k: v for k, v in row.items() if k != "contacts"}), flush=True)
        rows.append(row)
    mean = {
        k: float(np.mean([r["rmse_mm"][k] for r in rows if k in r["rmse_mm"]]))
        for k in map(str, TOUCH_COUNTS)
        if any(k in r["rmse_mm"] for r in rows)
    }
    print(json.dumps(dict(mean_rmse_mm=mean)), flush=True)
    result = dict(
        benchmark="bench_fusion",
        quick=args.quick,
        support_plane=args.support_plane,
        free_space=args.free_space,
        s2_view=args.s2_view,
        symmetry=dict(on=args.symmetry, penalty=args.sym_penalty, angle=args.sym_angle),
        free=dict(
            stride=args.free_stride,
            voxel=args.free_voxel,
            scale=args.free_scale,
            ball=args.free_ball,
            cap=args.free_cap,
        ),
        sensing_joints=sensing_joints(args),
        target_points=args.target_points,
        merge_distance=args.merge_distance,
        strategy=args.strategy,
        touches=TOUCH_COUNTS,
        gpis=vars(params),
        rows=rows,
        mean_rmse_mm=mean,
    )
    args.json.parent.mkdir(parents=True, exist_ok=True)
    cli.write_text_atomic(args.json, json.dumps(result, indent=2))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
