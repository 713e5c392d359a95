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
table, so the estimate is cut at the table's plane.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import trimesh

from vhdrake import objects
from vhdrake.core.contact import contacts_to_arrays
from vhdrake.experiments.metrics import surface_error
from vhdrake.exploration import STRATEGIES
from vhdrake.exploration.visuo_haptic import TouchPlanParams, explore_geometric
from vhdrake.station.grasp_scene import SENSING_XY, look_at
from vhdrake.surface.estimate import GpisParams, estimate_surface

TOUCH_COUNTS = (0, 1, 3, 5)


def run_object(
    name: str, params: GpisParams, max_touches: int, support_plane: bool, strategy: str
) -> dict:
    t0 = time.perf_counter()
    cloud, X_WO, table_z = look_at(name, SENSING_XY)
    pts, nrm = cloud.points, cloud.normals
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
    )
    cp, cn = contacts_to_arrays(s2.contacts)
    for k in TOUCH_COUNTS:  # when S2 stopped early, the estimate stays as it was
        est = estimate_surface(pts, nrm, cp[:k], cn[:k], params)
        if est.mesh is not None:
            row["rmse_mm"][str(k)] = 1e3 * surface_error(est.mesh, truth_W).rmse
    row["touches"] = len(cp)
    row["misses"] = s2.misses
    row["contacts"] = np.hstack([cp, cn]).round(6).tolist()
    row["wall_s"] = time.perf_counter() - t0
    return row


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", type=Path, required=True, help="where to write results")
    parser.add_argument("--quick", action="store_true", help="3 objects")
    parser.add_argument("--objects", nargs="*", help="object names (default: the test set)")
    parser.add_argument(
        "--support_plane",
        action="store_true",
        help="cut the estimate at the table plane (GpisParams.support_z; not in the thesis)",
    )
    parser.add_argument("--strategy", default="igef", choices=STRATEGIES, help="S2 touch rating")
    parser.add_argument(
        "--radius_min", type=float, default=None, help="GpisParams.radius_min (thin-plate R), m"
    )
    parser.add_argument(
        "--radius_factor", type=float, default=None, help="GpisParams.radius_factor (R / extent)"
    )
    args = parser.parse_args(argv)
    names = args.objects or list(objects.TEST_SET_YCB)
    if args.quick:
        names = names[:3]
    params = GpisParams()
    if args.radius_min is not None:
        params = dataclasses.replace(params, radius_min=args.radius_min)
    if args.radius_factor is not None:
        params = dataclasses.replace(params, radius_factor=args.radius_factor)
    rows = []
    for name in names:
        row = run_object(name, params, max(TOUCH_COUNTS), args.support_plane, args.strategy)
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
        strategy=args.strategy,
        touches=TOUCH_COUNTS,
        gpis=vars(params),
        rows=rows,
        mean_rmse_mm=mean,
    )
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
