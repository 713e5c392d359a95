"""Benchmark: visuo-haptic fusion (thesis §4.2.3) — surface RMSE with 0, 1, 3 and 5 touches.

Each object of the thesis test set (12 YCB objects, Fig 4.5) rests on the station's table.
The head camera renders it, the S1 pipeline extracts about 100 points with normals, and one
GPIS fuses them with touches on the back: each touch goes to the point of the current
estimate's surface with the largest GP variance (GP-V, eq 3.57), approached along the
estimate's inward normal (or, when that misses the object, towards the centroid of the seen
points) and executed geometrically against the ground truth
(:func:`vhdrake.touch.geometric_touch`, fingertip sphere r = 5 mm). Reported: symmetric
surface RMSE of the estimate against the ground-truth mesh after 0, 1, 3 and 5 touches.
``--support_plane`` adds what the thesis's GPIS does not use: the object rests on the table, so
the estimate is cut at the table's plane.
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
from vhdrake.metrics import surface_error
from vhdrake.station import load_scenario
from vhdrake.surface_estimate import GpisParams, estimate_surface
from vhdrake.systems.object_cloud_extractor import LookAtObject
from vhdrake.touch import geometric_touch

TOUCH_COUNTS = (0, 1, 3, 5)
STANDOFF = 0.08  # m: a touch starts this far out along the estimated normal
TABLE_MARGIN = 0.01  # m: touch targets lie at least this far above the table


def look(name: str, xy=(0.6, -0.15), yaw_deg: float = 0.0):
    """Render the object on the station and extract its cloud: (points, normals, X_WO, table z)."""
    scenario = load_scenario(
        data=f"object:\n  name: {name}\n  collision: convex_hull\n  resting: true\n"
        f"  xy: [{xy[0]}, {xy[1]}]\n  yaw_deg: {yaw_deg}\ncamera:\n  enabled: true\n"
    )
    cloud, status, X_WO = LookAtObject(scenario)
    return cloud.points, cloud.normals, X_WO, scenario.table.top_height, status


def next_touch_target(estimate, table_z: float, excluded: list[np.ndarray]):
    """GP-V: the estimate's surface vertex of largest variance above the table."""
    verts = np.asarray(estimate.mesh.vertices)
    normals = estimate.surface_normals(verts)
    ok = verts[:, 2] > table_z + TABLE_MARGIN
    for p in excluded:  # targets whose touch missed
        ok &= np.linalg.norm(verts - p, axis=1) > 0.02
    if not np.any(ok):
        return None, None
    var = estimate.variance(verts[ok])
    i = int(np.argmax(var))
    return verts[ok][i], normals[ok][i]


def run_object(name: str, params: GpisParams, max_touches: int, support_plane: bool) -> dict:
    t0 = time.perf_counter()
    pts, nrm, X_WO, table_z, status = look(name)
    obj = objects.load(name, collision="convex_hull")
    truth_W = trimesh.Trimesh(X_WO.multiply(obj.mesh.vertices.T).T, obj.mesh.faces)
    row = dict(
        object=name,
        visual_points=len(pts),
        perception_status=status,
        rmse_mm={},
        misses=0,
        contacts=[],
    )
    if status != "ok":
        return row
    if support_plane:  # the object rests on the table: the estimate is cut at its plane
        params = dataclasses.replace(params, support_z=table_z)
    estimate = estimate_surface(pts, nrm, np.empty((0, 3)), np.empty((0, 3)), params)
    centroid = pts.mean(axis=0)
    excluded, touches = [], 0
    while True:
        if touches in TOUCH_COUNTS and estimate.mesh is not None:
            row["rmse_mm"][str(touches)] = 1e3 * surface_error(estimate.mesh, truth_W).rmse
        if touches >= max_touches or estimate.mesh is None:
            break
        target, n_est = next_touch_target(estimate, table_z, excluded)
        if target is None:
            break
        start = target + STANDOFF * n_est
        t = float(touches + 1)
        try:
            contact = geometric_touch(obj, X_WO, start, -n_est, max_travel=2 * STANDOFF, time=t)
            blocked = False
        except ValueError:  # the estimate's surface lies inside the object: start is blocked
            contact, blocked = None, True
        if contact is None:
            excluded.append(target)  # do not pick this target again
        if contact is None and not blocked:  # the estimate is off here: aim at the centroid
            towards = centroid - start
            travel = float(np.linalg.norm(towards)) + STANDOFF
            contact = geometric_touch(obj, X_WO, start, towards, max_travel=travel, time=t)
        seen = np.array([c[:3] for c in row["contacts"]]).reshape(-1, 3)
        if contact is not None and np.any(np.linalg.norm(seen - contact.p_W, axis=1) < 0.01):
            contact = None  # the same spot again: no new information
        if contact is None:
            row["misses"] += 1
            excluded.append(target)
            if row["misses"] > 20:
                break
            continue
        touches += 1
        row["contacts"].append(np.concatenate([contact.p_W, contact.n_W]).tolist())
        estimate = estimate.with_contacts(contact.p_W[None], contact.n_W[None])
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
    args = parser.parse_args(argv)
    names = args.objects or list(objects.TEST_SET_YCB)
    if args.quick:
        names = names[:3]
    params = GpisParams()
    rows = []
    for name in names:
        row = run_object(name, params, max(TOUCH_COUNTS), args.support_plane)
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
