"""Benchmark: surface reconstruction with and without normals (simulation rows of Table 3.6).

Box, sphere, cylinder and the YCB banana (011) are each reconstructed from the same 30 surface
contacts sampled from the ground-truth mesh (fixed seed), once noise-free and once with the
fingertip sensor's noise (7.3° RMS normal error, 1 mm RMS position error), by GPIS with
normals (§3.2.2) and by the Williams–Fitzgibbon formulation without. Reported per object:
symmetric surface RMSE (mm) and normal RMSE (deg); the thesis reports about 50 % lower RMSE
with normals. A third variant adds vhdrake's optional sphere prior mean to GPIS with normals.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from vhdrake import objects
from vhdrake.core import cli
from vhdrake.experiments.metrics import surface_error
from vhdrake.perception.tactile_noise import (
    THESIS_NORMAL_ERROR_DEG,
    perturb_normals,
    perturb_positions,
)
from vhdrake.surface.estimate import GpisParams, estimate_surface

OBJECTS = ("box", "sphere", "cylinder", "011_banana")
THESIS_TABLE_3_6 = {  # simulation rows: (RMSE mm, normal error deg) without / with normals
    "box": ((5.2, 25), (2.7, 17)),
    "sphere": ((1.9, 6), (0.5, 1)),
    "cylinder": ((6.0, 27), (3.2, 17)),
    "011_banana": ((5.9, 27), (1.8, 10)),
}


VARIANTS = {  # name: GpisParams overrides
    "with_normals": dict(use_normals=True),  # thesis §3.2.2 (zero prior mean)
    "with_normals_sphere_prior": dict(use_normals=True, prior_mean="sphere"),
    "without_normals": dict(use_normals=False),  # Williams & Fitzgibbon
}


def reconstruct(obj, points, normals, variant: dict, resolution: int) -> dict:
    params = GpisParams(mesh_resolution=resolution, variance_length_scale=None, **variant)
    t = time.perf_counter()
    est = estimate_surface(np.empty((0, 3)), np.empty((0, 3)), points, normals, params)
    elapsed = time.perf_counter() - t
    if est.mesh is None:
        raise RuntimeError(f"{obj.name}: no surface estimate ({est.status})")
    err = surface_error(est.mesh, obj)
    return dict(
        rmse_mm=1e3 * err.rmse,
        normal_deg=err.normal_rmse_deg,
        hausdorff_mm=1e3 * err.hausdorff,
        fit_and_mesh_s=elapsed,
    )


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--json",
        type=cli.output_file(make_parents=True),
        required=True,
        help="where to write results",
    )
    parser.add_argument("--quick", action="store_true", help="coarser meshes (32 samples)")
    parser.add_argument("--contacts", type=cli.positive_int, default=30)
    parser.add_argument("--seed", type=cli.nonnegative_int, default=0)
    parser.add_argument(
        "--resolution", type=cli.int_in_range(4, 256), default=64, help="marching-cubes samples"
    )
    cli.add_standard_arguments(parser)
    args = parser.parse_args(argv)
    resolution = 32 if args.quick else args.resolution

    rows = []
    for name in OBJECTS:
        obj = objects.load(name, collision="convex_hull")
        rng = np.random.default_rng(args.seed)
        points, normals = objects.sample_surface(obj, args.contacts, rng)
        noisy_rng = np.random.default_rng(args.seed + 1)
        noisy = (
            perturb_positions(points, 1e-3, noisy_rng),
            perturb_normals(normals, THESIS_NORMAL_ERROR_DEG, noisy_rng),
        )
        row = dict(object=name)
        for label, (p, n) in (("noise_free", (points, normals)), ("noisy", noisy)):
            row[label] = {v: reconstruct(obj, p, n, kw, resolution) for v, kw in VARIANTS.items()}
        thesis = THESIS_TABLE_3_6[name]
        row["thesis"] = dict(
            without_normals=dict(rmse_mm=thesis[0][0], normal_deg=thesis[0][1]),
            with_normals=dict(rmse_mm=thesis[1][0], normal_deg=thesis[1][1]),
        )
        print(json.dumps(row), flush=True)
        rows.append(row)

    summary = {}
    for label in ("noise_free", "noisy"):
        wo = np.mean([r[label]["without_normals"]["rmse_mm"] for r in rows])
        summary[label] = dict(mean_rmse_without_mm=wo)
        for v in ("with_normals", "with_normals_sphere_prior"):
            w = np.mean([r[label][v]["rmse_mm"] for r in rows])
            better = [
                r["object"]
                for r in rows
                if r[label][v]["rmse_mm"] < r[label]["without_normals"]["rmse_mm"]
            ]
            summary[label][v] = dict(
                mean_rmse_mm=w, rmse_reduction=1.0 - w / wo, better_than_without_on=better
            )
    print(json.dumps(summary), flush=True)
    result = dict(
        benchmark="bench_reconstruction",
        quick=args.quick,
        contacts=args.contacts,
        seed=args.seed,
        resolution=resolution,
        rows=rows,
        summary=summary,
    )
    args.json.parent.mkdir(parents=True, exist_ok=True)
    cli.write_text_atomic(args.json, json.dumps(result, indent=2))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
