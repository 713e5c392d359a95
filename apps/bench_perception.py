"""Benchmark: S1's NumPy stages against Drake's ``PointCloud`` operations on rendered clouds.

For each object the station's head camera renders the scene (the object resting on the table
at ``SENSING_XY``, the robot's pixels filtered out) and the depth cloud that S1's extractor
receives is captured. Each stage of :func:`vhdrake.perception.object_cloud.extract_object_cloud`
then runs twice on the same input (S1's own output of the previous stage), ours and Drake's:

* crop: the workspace box test (:func:`~vhdrake.perception.object_cloud.crop_to_box`) against
  ``PointCloud.Crop`` with the box cast to float32 (Drake's storage type);
* fine voxel: ``voxel_points`` (2 mm centroids) against ``VoxelizedDownSample``;
* normals: PCA over the k nearest points against ``EstimateNormals(radius, k)`` +
  ``FlipNormalsTowardPoint`` (a radius wider than the object, i.e. pure k-NN as ours, and
  1 cm);
* final down-sampling: the voxel-size bisection of ``downsample_to`` with our per-voxel mean
  against the same bisection with ``VoxelizedDownSample``.

Outputs are compared as point sets (same count, same voxel partition, max position difference
in m, same order), normals by the angle in degrees; times are the best of a few interleaved
runs, single-threaded (Drake's ``parallelize`` left off; the load average is recorded). End
to end, an all-Drake variant of S1 is compared to ours.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import numpy as np
from scipy.spatial import cKDTree

from vhdrake.core import cli
from vhdrake.perception import object_cloud as s1

OBJECTS = (
    "cylinder",
    "057_racquetball",
    "006_mustard_bottle",
    "003_cracker_box",
    "005_tomato_soup_can",
    "035_power_drill",
)
OBJECTS_QUICK = ("cylinder", "003_cracker_box")
NORMAL_RADIUS_SMALL = 0.01  # m, a Drake-style neighbourhood radius for comparison


def render_s1_input(name: str, xy, yaw_deg: float = 0.0):
    """The depth cloud S1 receives for ``name`` resting at ``xy`` (W, m), turned by ``yaw_deg``.

    Returns ``(points (N, 3) in W, m, float32 values as float64; p_WC camera position in W, m;
    PerceptionParams with the scenario's workspace crop)``.
    """
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from vhdrake.station import MakeVhStation, fix_station_inputs, load_scenario
    from vhdrake.station.wiring import AddObjectCloudExtractor

    scenario = load_scenario(
        text=f"object:\n  name: {name}\n  collision: convex_hull\n  resting: true\n"
        f"  xy: [{float(xy[0])}, {float(xy[1])}]\n  yaw_deg: {float(yaw_deg)}\n"
        "camera:\n  enabled: true\n"
    )
    params = s1.PerceptionParams()
    builder = DiagramBuilder()
    station = builder.AddSystem(MakeVhStation(scenario))
    station.set_name("station")
    extractor = AddObjectCloudExtractor(builder, station, params, period=0.03)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    fix_station_inputs(station, station.GetMyContextFromRoot(context))
    Simulator(diagram, context).AdvanceTo(0.06)
    extractor_context = extractor.GetMyContextFromRoot(context)
    cloud = extractor.point_cloud_input_port().Eval(extractor_context)
    X_WC = extractor.camera_pose_input_port().Eval(extractor_context)
    points = np.asarray(cloud.xyzs(), dtype=np.float64).T
    return points, X_WC.translation().copy(), params


def race(repeat: int, *fns) -> list[tuple[float, object]]:
    """(Shortest wall time in s, last result) of each of ``fns`` over ``repeat`` rounds; the
    functions take turns within a round, so a busy machine slows them alike."""
    best, outs = [np.inf] * len(fns), [None] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            t = time.perf_counter()
            outs[i] = fn()
            best[i] = min(best[i], time.perf_counter() - t)
    return list(zip(best, outs, strict=True))


def drake_voxel(points, voxel: float, normals=None):
    """``PointCloud.VoxelizedDownSample``: (points, normals or None), float64 arrays."""
    cloud = s1.make_point_cloud(points, normals).VoxelizedDownSample(voxel)
    p = np.asarray(cloud.xyzs(), dtype=np.float64).T
    if normals is None:
        return p, None
    n = np.asarray(cloud.normals(), dtype=np.float64).T
    keep = np.linalg.norm(n, axis=1) > 0.5  # Drake leaves a zero normal where normals cancel
    return p[keep], n[keep]


def drake_normals(points, neighbours: int, viewpoint, radius: float):
    """``EstimateNormals(radius, k)`` then ``FlipNormalsTowardPoint(viewpoint)``."""
    cloud = s1.make_point_cloud(points)
    all_assigned = cloud.EstimateNormals(radius, neighbours)
    cloud.FlipNormalsTowardPoint(np.asarray(viewpoint, dtype=np.float32))
    return np.asarray(cloud.normals(), dtype=np.float64).T, bool(all_assigned)


def bisect_downsample(points, normals, target: int, voxel_fn):
    """``downsample_to``'s bisection with a pluggable per-voxel mean; also returns the voxel."""
    if len(points) <= target:
        return points, normals, None
    extent = float(np.max(np.ptp(points, axis=0)))
    lo, hi = 1e-4, max(extent, 1e-3)
    best, best_voxel = voxel_fn(points, normals, hi), hi
    for _ in range(30):
        mid = np.sqrt(lo * hi)
        p, n = voxel_fn(points, normals, mid)
        if len(p) > target:
            lo = mid
        else:
            hi, best, best_voxel = mid, (p, n), mid
        if abs(len(best[0]) - target) <= max(2, target // 20):
            break
    return best[0], best[1], best_voxel


def ours_voxel(points, normals, voxel):
    return s1.voxel_downsample(points, normals, voxel)


def drake_voxel_with_normals(points, normals, voxel):
    return drake_voxel(points, voxel, normals)


def angles_deg(a, b) -> np.ndarray:
    """Angle between corresponding rows of a and b (b need not be unit), degrees."""
    cos = np.sum(a * b, axis=1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def compare_sets(ours, theirs) -> dict:
    """Point-set agreement: counts, one-to-one nearest match, max distance (m), same order."""
    row = dict(ours=len(ours), drake=len(theirs))
    if len(ours) == 0 or len(theirs) == 0:
        return row | dict(same_count=len(ours) == len(theirs))
    d_ab, i_ab = cKDTree(theirs).query(ours)
    d_ba, _ = cKDTree(ours).query(theirs)
    one_to_one = len(ours) == len(theirs) and len(np.unique(i_ab)) == len(ours)
    return row | dict(
        same_count=len(ours) == len(theirs),
        one_to_one=bool(one_to_one),
        max_distance_m=float(max(d_ab.max(), d_ba.max())),
        same_order=bool(one_to_one and np.array_equal(i_ab, np.arange(len(ours)))),
        identical=bool(np.array_equal(ours, theirs)),
        match=i_ab,
    )


def staged_pipeline(points, p_WC, params, drake: frozenset = frozenset()):
    """:func:`extract_object_cloud`'s "ok" path with the stages named in ``drake`` swapped for
    Drake's (``crop``, ``fine_voxel``, ``normals``, ``downsample``; ``crop`` is
    ``PointCloud.Crop`` with the box cast to float32). Returns (points, normals)."""
    pts = points[np.all(np.isfinite(points), axis=1)]
    lo, hi = np.asarray(params.crop_lower, float), np.asarray(params.crop_upper, float)
    if "crop" in drake:
        cloud = s1.make_point_cloud(pts).Crop(lo.astype(np.float32), hi.astype(np.float32))
        pts = np.ascontiguousarray(np.asarray(cloud.xyzs(), dtype=np.float64).T)
    else:
        pts = s1.crop_to_box(pts, lo, hi)
    rng = np.random.default_rng(params.seed)
    n, d, _ = s1.fit_plane_ransac(pts, params.ransac_iterations, params.ransac_threshold, rng)
    pts = pts[pts @ n - d > params.table_clearance]
    if "fine_voxel" in drake:
        pts = drake_voxel(pts, params.fine_voxel)[0]
    else:
        pts = s1.voxel_points(pts, params.fine_voxel)
    pts = pts[s1.largest_cluster_near(pts, params.cluster_distance, 0.5 * (lo + hi))]
    pts = pts[
        s1.remove_statistical_outliers(pts, params.outlier_neighbours, params.outlier_std_ratio)
    ]
    if "normals" in drake:
        radius = float(np.linalg.norm(np.ptp(pts, axis=0))) + 1e-3  # every k-NN is in range
        normals, _ = drake_normals(pts, params.normal_neighbours, p_WC, radius)
    else:
        normals = s1.estimate_normals(pts, params.normal_neighbours, p_WC)
    fn = drake_voxel_with_normals if "downsample" in drake else ours_voxel
    p, nrm, _ = bisect_downsample(pts, normals, params.target_points, fn)
    return p, nrm


def measure_object(name: str, xy, repeat: int) -> dict:
    t = time.perf_counter()
    points, p_WC, params = render_s1_input(name, xy)
    render_s = time.perf_counter() - t
    params.crop_lower, params.crop_upper = list(params.crop_lower), list(params.crop_upper)
    lo, hi = np.asarray(params.crop_lower, float), np.asarray(params.crop_upper, float)
    row = dict(object=name, depth_points=len(points), render_s=render_s)

    # 1. Crop.
    finite = points[np.all(np.isfinite(points), axis=1)]
    cloud = s1.make_point_cloud(finite)
    (t_np, ours), (t_crop, cropped) = race(
        repeat,
        lambda: s1.crop_to_box(finite, lo, hi),
        lambda: cloud.Crop(lo.astype(np.float32), hi.astype(np.float32)),
    )
    drake = np.asarray(cropped.xyzs(), dtype=np.float64).T
    row["crop"] = dict(
        points_in=len(finite),
        kept=len(ours),
        identical_float32_box=bool(np.array_equal(ours, drake)),
        box_float32_rounding_m=float(
            max(np.abs(lo.astype(np.float32) - lo).max(), np.abs(hi.astype(np.float32) - hi).max())
        ),
        numpy_s=t_np,
        drake_s=t_crop,
        time_ratio_drake_over_numpy=t_crop / t_np,
    )

    # 2. Fine voxel averaging (S1's table-free points).
    rng = np.random.default_rng(params.seed)
    n, d, _ = s1.fit_plane_ransac(ours, params.ransac_iterations, params.ransac_threshold, rng)
    above = ours[ours @ n - d > params.table_clearance]
    (t_ours, fine), (t_drake, (fine_drake, _)) = race(
        repeat,
        lambda: s1.voxel_points(above, params.fine_voxel),
        lambda: drake_voxel(above, params.fine_voxel),
    )
    cmp = compare_sets(fine, fine_drake)
    cmp.pop("match", None)
    row["fine_voxel"] = dict(
        voxel_m=params.fine_voxel,
        points_in=len(above),
        **cmp,
        ours_s=t_ours,
        drake_s=t_drake,
        time_ratio_drake_over_ours=t_drake / t_ours,
    )

    # 3. Normals (on S1's segmented object points).
    obj = fine[s1.largest_cluster_near(fine, params.cluster_distance, 0.5 * (lo + hi))]
    obj = obj[
        s1.remove_statistical_outliers(obj, params.outlier_neighbours, params.outlier_std_ratio)
    ]
    k = params.normal_neighbours
    knn_radius = float(np.linalg.norm(np.ptp(obj, axis=0))) + 1e-3  # every k-NN is in range
    radii = (("knn", knn_radius), ("radius_1cm", NORMAL_RADIUS_SMALL))
    (t_ours, normals), *theirs = race(
        repeat,
        lambda: s1.estimate_normals(obj, k, p_WC),
        *[lambda radius=radius: drake_normals(obj, k, p_WC, radius) for _, radius in radii],
    )
    row["normals"] = dict(points=len(obj), neighbours=k, ours_s=t_ours)
    for (label, radius), (t_drake, (nd, all_assigned)) in zip(radii, theirs, strict=True):
        ang = angles_deg(normals, nd)
        row["normals"][label] = dict(
            radius_m=radius,
            all_assigned=all_assigned,
            unassigned=int(np.sum(~np.isfinite(ang))),
            angle_mean_deg=float(np.nanmean(ang)),
            angle_p99_deg=float(np.nanpercentile(ang, 99)),
            angle_max_deg=float(np.nanmax(ang)),
            above_1deg=int(np.sum(ang > 1.0)),
            drake_s=t_drake,
            time_ratio_drake_over_ours=t_drake / t_ours,
        )

    # 4. Final down-sampling to about target_points.
    target = params.target_points
    (t_ours, (p_ours, n_ours, voxel)), (t_drake, (p_drake, n_drake, voxel_drake)) = race(
        repeat,
        lambda: bisect_downsample(obj, normals, target, ours_voxel),
        lambda: bisect_downsample(obj, normals, target, drake_voxel_with_normals),
    )
    reference = s1.downsample_to(obj, normals, target)
    cmp = compare_sets(p_ours, p_drake)
    match = cmp.pop("match", None)
    at_voxel = dict(same_voxel=bool(voxel == voxel_drake), voxel_m=voxel)
    if match is not None:
        at_voxel["normal_angle_max_deg"] = float(np.max(angles_deg(n_ours, n_drake[match])))
    row["downsample"] = dict(
        points_in=len(obj),
        target=target,
        bisection_mirrors_downsample_to=bool(
            np.array_equal(p_ours, reference[0]) and np.array_equal(n_ours, reference[1])
        ),
        **cmp,
        **at_voxel,
        ours_s=t_ours,
        drake_s=t_drake,
        time_ratio_drake_over_ours=t_drake / t_ours,
    )

    # 5. End to end.
    everything = frozenset({"crop", "fine_voxel", "normals", "downsample"})
    (t_s1, result), (t_np, (p_np, n_np)), (t_dr, (p_dr, n_dr)) = race(
        repeat,
        lambda: s1.extract_object_cloud(points, p_WC, params),
        lambda: staged_pipeline(points, p_WC, params),
        lambda: staged_pipeline(points, p_WC, params, everything),
    )
    cmp = compare_sets(p_np, p_dr)
    match = cmp.pop("match", None)
    if len(p_np) and len(p_dr):
        _, nearest = cKDTree(p_dr).query(p_np)
        cmp["normal_angle_mean_deg"] = float(np.mean(angles_deg(n_np, n_dr[nearest])))
        cmp["normal_angle_max_deg"] = float(np.max(angles_deg(n_np, n_dr[nearest])))
    row["end_to_end"] = dict(
        status=result.status,
        points=len(result.points),
        s1_identical_to_staged_numpy=bool(
            np.array_equal(result.points, p_np) and np.array_equal(result.normals, n_np)
        ),
        s1_s=t_s1,
        all_numpy_s=t_np,
        all_drake=cmp | dict(s=t_dr, time_ratio_over_numpy=t_dr / t_np),
    )
    return row


def summarise(rows: list[dict]) -> dict:
    def every(stage, key):
        return all(bool(r[stage].get(key)) for r in rows)

    def worst(stage, key, sub=None):
        return float(max((r[stage][sub] if sub else r[stage])[key] for r in rows))

    return dict(
        crop_identical_float32_box=every("crop", "identical_float32_box"),
        crop_drake_over_numpy_time_max=worst("crop", "time_ratio_drake_over_numpy"),
        fine_voxel_same_partition=every("fine_voxel", "one_to_one"),
        fine_voxel_identical=every("fine_voxel", "identical"),
        fine_voxel_same_order=every("fine_voxel", "same_order"),
        fine_voxel_max_distance_m=worst("fine_voxel", "max_distance_m"),
        fine_voxel_drake_over_ours_time_max=worst("fine_voxel", "time_ratio_drake_over_ours"),
        normals_knn_angle_mean_deg_max=worst("normals", "angle_mean_deg", "knn"),
        normals_knn_angle_max_deg=worst("normals", "angle_max_deg", "knn"),
        normals_knn_drake_over_ours_time_max=worst("normals", "time_ratio_drake_over_ours", "knn"),
        normals_1cm_angle_max_deg=worst("normals", "angle_max_deg", "radius_1cm"),
        downsample_same_partition=every("downsample", "one_to_one"),
        downsample_identical=every("downsample", "identical"),
        downsample_max_distance_m=worst("downsample", "max_distance_m"),
        end_to_end_s1_identical_to_staged=every("end_to_end", "s1_identical_to_staged_numpy"),
        end_to_end_all_drake_max_distance_m=worst("end_to_end", "max_distance_m", "all_drake"),
    )


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--json",
        type=cli.output_file(make_parents=True),
        required=True,
        help="where to write results",
    )
    parser.add_argument("--quick", action="store_true", help=f"objects {OBJECTS_QUICK}, 2 runs")
    cli.add_standard_arguments(parser)
    args = parser.parse_args(argv)

    import pydrake

    from vhdrake.station.grasp_scene import SENSING_XY

    names = OBJECTS_QUICK if args.quick else OBJECTS
    repeat = 2 if args.quick else 3
    rows = []
    for name in names:
        row = measure_object(name, SENSING_XY, repeat)
        e2e, nrm = row["end_to_end"], row["normals"]["knn"]
        print(
            f"{name}: {row['crop']['kept']} cropped points, crop identical "
            f"{row['crop']['identical_float32_box']}, fine voxel same partition "
            f"{row['fine_voxel'].get('one_to_one')}, normals Δ mean {nrm['angle_mean_deg']:.2g}° "
            f"max {nrm['angle_max_deg']:.2g}°, S1 {e2e['points']} points, staged NumPy identical "
            f"{e2e['s1_identical_to_staged_numpy']}",
            flush=True,
        )
        rows.append(row)
    result = dict(
        benchmark="bench_perception",
        quick=args.quick,
        machine=dict(
            platform=platform.platform(),
            cpus=os.cpu_count(),
            load_average_1min=os.getloadavg()[0],  # the box is shared: timings are noisy
        ),
        drake=getattr(pydrake, "__version__", None) or _drake_version(),
        sensing_xy=list(SENSING_XY),
        summary=summarise(rows),
        rows=rows,
    )
    print(json.dumps(result["summary"], indent=1))
    args.json.parent.mkdir(parents=True, exist_ok=True)
    cli.write_text_atomic(args.json, json.dumps(result, indent=2, default=lambda x: x.item()))
    print(f"wrote {args.json}")


def _drake_version() -> str | None:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("drake")
    except PackageNotFoundError:
        return None


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
