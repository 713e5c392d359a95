"""Benchmark: fit + mesh time of the fused GPIS against the number of visual points.

The station's head camera renders each object (default: three training objects) and S1 keeps
``--points`` visual points (its voxel down-sampling target; the depth image holds thousands).
For each count, the exact GPIS (the thesis's formulation with normals, every point in one
joint system) and the ``voxel`` method (visual points averaged to ``--max_visual``) are fitted
and meshed; reported: fit and mesh wall times (s, one thread) and the symmetric surface RMSE
against the ground truth (mm), camera only, with the table plane and the camera's free space
(as ``bench_fusion --support_plane --free_space --support_contacts``) or without
(``--no_priors``). Times of one run, on one machine: compare them with each other only.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
import trimesh

from vhdrake import objects
from vhdrake.core import cli
from vhdrake.experiments.metrics import surface_error
from vhdrake.perception.object_cloud import PerceptionParams
from vhdrake.station.grasp_scene import SENSING_XY, look_at
from vhdrake.surface.estimate import GpisParams, _finish, estimate_surface, mesh_bounds

DEFAULT_OBJECTS = ("008_pudding_box", "019_pitcher_base", "025_mug")


def one(cloud, table_z, truth, params: GpisParams, priors: bool) -> dict:
    pts, nrm = cloud.points, cloud.normals
    free = {}
    if priors:
        box = mesh_bounds(pts, params.mesh_padding)
        box[0, 2] = max(box[0, 2], table_z + 0.002)
        fp, fd = cloud.view.free_evidence(box[0], box[1], stride=2, voxel=0.015, near_points=pts)
        free = dict(free_points=fp, free_distances=fd)
    t0 = time.perf_counter()
    est = estimate_surface(pts, nrm, [], [], _no_mesh(params), **free)
    t1 = time.perf_counter()
    est = _finish(est.gpis, est.variance_gpis, est.num_visual, 0, params)
    t2 = time.perf_counter()
    rmse = 1e3 * surface_error(est.mesh, truth).rmse if est.mesh is not None else None
    return dict(fit_s=t1 - t0, mesh_s=t2 - t1, rmse_mm=rmse, gpis_points=est.num_visual)


def _no_mesh(params: GpisParams) -> GpisParams:
    """The same model with a 3³ grid, so that estimate_surface's time is the fit's."""
    import dataclasses

    return dataclasses.replace(params, mesh_resolution=3)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", type=cli.output_file(make_parents=True), required=True)
    parser.add_argument("--quick", action="store_true", help="one object, fewer counts")
    parser.add_argument("--objects", nargs="*", default=list(DEFAULT_OBJECTS))
    parser.add_argument(
        "--points", nargs="*", type=cli.positive_int, default=[100, 200, 400, 800, 1600]
    )
    parser.add_argument("--max_visual", type=cli.positive_int, default=400)
    parser.add_argument("--no_priors", action="store_true")
    cli.add_standard_arguments(parser, objects)
    args = parser.parse_args(argv)
    names, counts = args.objects, args.points
    if args.quick:
        names, counts = names[:1], [c for c in counts if c <= 400]
    rows = []
    for name in names:
        obj = objects.load(name, collision="convex_hull")
        for n in counts:
            cloud, X_WO, table_z = look_at(
                name, SENSING_XY, perception=PerceptionParams(target_points=n)
            )
            truth = trimesh.Trimesh(X_WO.multiply(obj.mesh.vertices.T).T, obj.mesh.faces)
            for method in ("exact", "voxel"):
                params = GpisParams(
                    method=method,
                    max_visual=args.max_visual,
                    support_z=None if args.no_priors else table_z,
                    support_contacts=not args.no_priors,
                )
                row = dict(object=name, target_points=n, visual_points=len(cloud.points))
                row.update(method=method, **one(cloud, table_z, truth, params, not args.no_priors))
                print(json.dumps(row), flush=True)
                rows.append(row)
    summary = {}
    for method in ("exact", "voxel"):
        for n in counts:
            sel = [r for r in rows if r["method"] == method and r["target_points"] == n]
            summary[f"{method}@{n}"] = {
                k: float(np.mean([r[k] for r in sel if r[k] is not None]))
                for k in ("visual_points", "gpis_points", "fit_s", "mesh_s", "rmse_mm")
            }
    print(json.dumps(summary, indent=1))
    args.json.parent.mkdir(parents=True, exist_ok=True)
    cli.write_text_atomic(
        args.json,
        json.dumps(
            dict(
                benchmark="bench_fusion_scaling",
                priors=not args.no_priors,
                rows=rows,
                summary=summary,
            ),
            indent=2,
        ),
    )
    print(f"wrote {args.json}")


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
