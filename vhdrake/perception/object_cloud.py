"""Visual perception (thesis §4.2.3, stage S1): depth point cloud → object points with normals.

Pure NumPy/SciPy on (N, 3) arrays in the world frame W (metres), so every step can be tested
without a renderer; :class:`~vhdrake.systems.sensors.object_cloud_extractor.ObjectCloudExtractor`
wraps :func:`extract_object_cloud` as a Drake system. The pipeline:

1. keep finite points inside the workspace box (``crop_lower``/``crop_upper``, :func:`crop_to_box`);
2. find the table by RANSAC (:func:`fit_plane_ransac`) and keep what lies more than
   ``table_clearance`` above it;
3. keep the Euclidean cluster nearest the workspace centre (drops stray points and anything
   else on the table), then statistical outlier removal;
   (after a first 2 mm voxel averaging: the depth image over-samples close surfaces);
4. normals by PCA over the ``normal_neighbours`` nearest points, oriented towards the camera
   (a camera sees the outside, so these are outward normals);
5. voxel down-sampling to about ``target_points`` points (the thesis used about 100 to keep
   the GPIS small), averaging positions and normals per voxel.

Before step 1, on the station, the robot's own pixels are dropped from the depth image
(:func:`mask_depth_by_label` on the camera's label image, see
:class:`~vhdrake.systems.sensors.robot_self_filter.RobotSelfFilter`): a real robot filters its
body out using its kinematic model, and otherwise a hand above the object is segmented as the
object.

Drake's ``PointCloud`` operations, measured against these steps on head-camera clouds of six
objects (``apps/bench_perception.py``, ``results/bench_perception.json``):

* crop stays a NumPy mask: ``PointCloud.Crop`` keeps exactly the same points in the same order
  (with the box rounded inwards to float32, the type Drake stores), but is about 5× slower
  (40–90 ms more on a 250 000-point frame, where all of S1 takes ~0.1 s).
* 2 mm and final voxel averaging stay NumPy: ``VoxelizedDownSample`` bins into the same voxels
  (same count, one to one) but returns float32 centroids (up to 7e-8 m off) in hash order, and
  keeps a voxel whose normals cancel (with a zero normal); downstream, every seeded result
  would change by rounding and reordering.
* normals stay NumPy: ``EstimateNormals(radius, 16)`` with a radius that admits all 16
  nearest points, then ``FlipNormalsTowardPoint``, differs by 3e-4° on average and at most
  0.6° (where the 16th and 17th neighbours are equally far and the two k-NN searches break
  the tie differently), in float32, in 0.4–1.0× our time. With a 1 cm radius sparse regions
  get fewer neighbours (up to 8° off).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.perception import BaseField, Fields, PointCloud
from scipy.ndimage import binary_dilation
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree


def make_point_cloud(points, normals=None) -> PointCloud:
    """A Drake ``PointCloud`` from (N, 3) points in m and optional (N, 3) unit normals."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    fields = BaseField.kXYZs | (BaseField.kNormals if normals is not None else BaseField.kNone)
    cloud = PointCloud(len(points), Fields(fields))
    cloud.mutable_xyzs()[:] = points.T
    if normals is not None:
        normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
        if normals.shape != points.shape:
            raise ValueError(
                f"normals: expected shape {points.shape} (one per point), got {normals.shape}"
            )
        cloud.mutable_normals()[:] = normals.T
    return cloud


@dataclass(kw_only=True)
class PerceptionParams:
    """Parameters of the object-cloud pipeline (units in comments; frame W)."""

    crop_lower: list[float] | None = None  # workspace box lower corner, m (None: no crop)
    crop_upper: list[float] | None = None  # workspace box upper corner, m
    ransac_iterations: int = 100  # plane hypotheses
    ransac_threshold: float = 0.004  # plane inlier distance, m
    table_clearance: float = 0.006  # keep points at least this far above the table, m
    fine_voxel: float = 0.002  # first down-sampling of the dense object points, m
    cluster_distance: float = 0.01  # Euclidean clustering link distance, m
    outlier_neighbours: int = 12  # statistical outlier removal: neighbours
    outlier_std_ratio: float = 2.0  # ... and threshold in standard deviations
    normal_neighbours: int = 16  # PCA neighbourhood for normals
    target_points: int = 100  # voxel down-sampling target (thesis §4.2.3)
    # Clusters (≥ 10 % of the points) within this xy distance of the chosen one join it, m;
    # None: the chosen cluster alone (see largest_cluster_near). On the station a tall
    # block's top beyond the camera's 0.35 m minimum depth splits it from the front face
    # (bench_fusion, 036_wood_block camera-only 39 → 17 mm; other training objects unchanged).
    merge_distance: float | None = 0.08
    min_points: int = 10  # fewer object points than this: "no object"
    seed: int = 0  # RANSAC sampling seed
    # Robot self-filter (used by AddObjectCloudExtractor, before the cloud is built):
    self_filter: bool = True  # drop depth pixels the label image assigns to the robot
    self_filter_margin: int = 2  # px, grow the robot's mask by this much (8-connected)


@dataclass(frozen=True)
class ObjectCloud:
    """Result of :func:`extract_object_cloud`: points (N, 3) and outward normals (N, 3) in W.

    ``status`` is ``"ok"``, ``"empty_depth"`` (no valid depth at all) or ``"no_object"`` (no
    points left after table removal and segmentation); ``table`` is the plane (n, d) with
    ``n·p = d`` and n pointing up, or None; ``viewpoint`` the camera position (W, m) it was
    seen from, or None; ``view`` the depth image it came from (a
    :class:`~vhdrake.perception.free_space.DepthView`: free-space evidence), or None.
    """

    points: np.ndarray
    normals: np.ndarray
    status: str
    table: tuple[np.ndarray, float] | None = None
    viewpoint: np.ndarray | None = None
    view: object | None = None

    @staticmethod
    def empty(status: str, table=None) -> ObjectCloud:
        return ObjectCloud(np.empty((0, 3)), np.empty((0, 3)), status, table)


def mask_depth_by_label(depth, label, labels, margin: int = 0) -> np.ndarray:
    """A copy of ``depth`` with the pixels whose label is in ``labels`` set to NaN (no depth).

    Args:
        depth: depth image (H, W) or (H, W, 1), m.
        label: the pixel-aligned label image (same shape), ``RenderLabel`` values.
        labels: the labels to drop (e.g. the robot's bodies).
        margin: grow the dropped region by this many pixels (8-connected), px.
    Returns:
        float32 array of ``depth``'s shape.
    """
    d = np.array(depth, dtype=np.float32)  # a copy
    lab = np.asarray(label)
    if d.ndim not in (2, 3) or (d.ndim == 3 and d.shape[2] != 1):
        raise ValueError(f"depth: expected shape (H, W) or (H, W, 1), got {d.shape}")
    if lab.shape != d.shape:
        raise ValueError(f"label: expected the depth image's shape {d.shape}, got {lab.shape}")
    if int(margin) != margin or margin < 0:
        raise ValueError(f"margin: expected a non-negative number of pixels, got {margin!r}")
    drop = np.isin(lab, np.asarray(list(labels), dtype=np.int64))
    if margin > 0 and drop.any():
        structure = np.ones((3, 3) if d.ndim == 2 else (3, 3, 1), dtype=bool)
        drop = binary_dilation(drop, structure=structure, iterations=int(margin))
    d[drop] = np.nan
    return d


def crop_to_box(points, lower, upper) -> np.ndarray:
    """The rows of ``points`` (N, 3) inside the closed box ``lower ≤ p ≤ upper`` (m), in order.

    Rows holding NaN are never inside.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    lower = np.asarray(lower, dtype=np.float64).reshape(3)
    upper = np.asarray(upper, dtype=np.float64).reshape(3)
    return p[np.all((p >= lower) & (p <= upper), axis=1)]


def fit_plane_ransac(points, iterations: int, threshold: float, rng: np.random.Generator):
    """Largest plane by RANSAC: (unit normal n with n_z ≥ 0, offset d with n·p = d, inliers).

    Hypotheses are scored on a random subset of at most 4000 points; the winner is refined by
    least squares on all its inliers.
    """
    p = np.asarray(points, dtype=np.float64)
    if len(p) < 3:
        raise ValueError(f"points: RANSAC needs at least 3 points, got {len(p)}")
    sample = p[rng.choice(len(p), min(len(p), 4000), replace=False)]
    best, best_count = None, -1
    for _ in range(iterations):
        a, b, c = p[rng.choice(len(p), 3, replace=False)]
        n = np.cross(b - a, c - a)
        length = np.linalg.norm(n)
        if length < 1e-12:
            continue
        n /= length
        count = int(np.sum(np.abs(sample @ n - n @ a) < threshold))
        if count > best_count:
            best, best_count = (n, float(n @ a)), count
    if best is None:
        raise ValueError("points: all RANSAC samples were degenerate (collinear points)")
    n, d = best
    inliers = np.abs(p @ n - d) < threshold
    centre = p[inliers].mean(axis=0)
    _, _, vt = np.linalg.svd(p[inliers] - centre, full_matrices=False)
    n = vt[2] * (1.0 if vt[2][2] >= 0 else -1.0)
    d = float(n @ centre)
    return n, d, np.abs(p @ n - d) < threshold


def largest_cluster_near(points, link: float, centre, merge: float | None = None) -> np.ndarray:
    """Boolean mask of the Euclidean cluster (link distance ``link``) nearest ``centre``.

    Among clusters holding at least 10 % of the points, the one whose centroid is closest to
    ``centre`` wins (so a large table remnant far away does not beat the object). ``merge``
    (m): the other such clusters that come within this horizontal (xy) distance of the winner
    join it — parts of one object that the view splits (a tall block's top beyond the
    camera's minimum range, its front face below).
    """
    tree = cKDTree(points)
    pairs = tree.query_pairs(link, output_type="ndarray")
    from scipy.sparse import coo_matrix

    n = len(points)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    counts = np.bincount(labels)
    candidates = np.flatnonzero(counts >= max(1, 0.1 * n))
    dist = [np.linalg.norm(points[labels == k].mean(axis=0) - centre) for k in candidates]
    best = candidates[int(np.argmin(dist))]
    mask = labels == best
    if merge is not None:
        chosen = cKDTree(points[mask, :2])
        for k in candidates:
            if k != best and np.min(chosen.query(points[labels == k, :2])[0]) < merge:
                mask |= labels == k
    return mask


def remove_statistical_outliers(points, neighbours: int, std_ratio: float) -> np.ndarray:
    """Mask of points whose mean distance to their neighbours is within mean + ratio·std."""
    k = min(neighbours + 1, len(points))
    if k < 2:
        return np.ones(len(points), dtype=bool)
    d, _ = cKDTree(points).query(points, k=k)
    mean = d[:, 1:].mean(axis=1)
    return mean <= mean.mean() + std_ratio * mean.std()


def estimate_normals(points, neighbours: int, viewpoint) -> np.ndarray:
    """PCA normals (N, 3) over ``neighbours`` nearest points, flipped to face ``viewpoint``."""
    k = min(max(3, neighbours), len(points))
    _, idx = cKDTree(points).query(points, k=k)
    nb = points[idx] - points[idx].mean(axis=1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", nb, nb)
    _, vecs = np.linalg.eigh(cov)
    normals = vecs[:, :, 0]  # eigenvector of the smallest eigenvalue
    flip = np.einsum("ij,ij->i", normals, np.asarray(viewpoint) - points) < 0
    normals[flip] *= -1.0
    return normals


def _voxel_index(points, voxel: float) -> tuple[np.ndarray, int]:
    """Voxel id of every point (N,) and the number of occupied voxels."""
    cells = np.floor(points / voxel).astype(np.int64)
    cells -= cells.min(axis=0)
    dims = cells.max(axis=0) + 1
    keys = (cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2]
    _, inverse = np.unique(keys, return_inverse=True)
    return inverse.reshape(-1), int(inverse.max()) + 1


def _voxel_mean(values, inverse, count) -> np.ndarray:
    return np.column_stack(
        [np.bincount(inverse, weights=values[:, i], minlength=count) for i in range(3)]
    )


def voxel_points(points, voxel: float) -> np.ndarray:
    """Centroids of the points in each cubic voxel of edge ``voxel`` m."""
    inverse, count = _voxel_index(points, voxel)
    return _voxel_mean(points, inverse, count) / np.bincount(inverse, minlength=count)[:, None]


def voxel_downsample(points, normals, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """Average points and normals per cubic voxel of edge ``voxel`` m."""
    inverse, count = _voxel_index(points, voxel)
    p = _voxel_mean(points, inverse, count) / np.bincount(inverse, minlength=count)[:, None]
    n = _voxel_mean(normals, inverse, count)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    keep = length[:, 0] > 1e-9  # opposite normals in one voxel cancel: drop it
    return p[keep], n[keep] / length[keep]


def downsample_to(points, normals, target: int) -> tuple[np.ndarray, np.ndarray]:
    """Voxel down-sampling with the voxel size bisected so about ``target`` points remain."""
    if len(points) <= target:
        return points, normals
    extent = float(np.max(np.ptp(points, axis=0)))
    lo, hi = 1e-4, max(extent, 1e-3)
    best = voxel_downsample(points, normals, hi)
    for _ in range(30):
        mid = np.sqrt(lo * hi)
        p, n = voxel_downsample(points, normals, mid)
        if len(p) > target:
            lo = mid
        else:
            hi, best = mid, (p, n)
        if abs(len(best[0]) - target) <= max(2, target // 20):
            break
    return best


def extract_object_cloud(points_W, p_WC, params: PerceptionParams) -> ObjectCloud:
    """Segment the object from a world-frame depth cloud (rows may be NaN/inf for no depth).

    Args:
        points_W: (N, 3) depth points in W, m.
        p_WC: camera position in W, m (normals are oriented towards it).
        params: :class:`PerceptionParams`.
    """
    pts = np.asarray(points_W, dtype=np.float64).reshape(-1, 3)
    p_WC = np.asarray(p_WC, dtype=np.float64).reshape(3)
    if not np.all(np.isfinite(p_WC)):
        raise ValueError(f"p_WC: expected a finite camera position, got {p_WC}")
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) == 0:
        return ObjectCloud.empty("empty_depth")
    centre = pts.mean(axis=0)
    if params.crop_lower is not None and params.crop_upper is not None:
        lo, hi = np.asarray(params.crop_lower, float), np.asarray(params.crop_upper, float)
        if lo.shape != (3,) or hi.shape != (3,) or np.any(hi <= lo):
            raise ValueError(
                f"crop_lower/crop_upper: expected 3-vectors with upper > lower, got {lo}, {hi}"
            )
        pts = crop_to_box(pts, lo, hi)
        centre = 0.5 * (lo + hi)
    if len(pts) < max(3, params.min_points):
        return ObjectCloud.empty("no_object")
    rng = np.random.default_rng(params.seed)
    n, d, _ = fit_plane_ransac(pts, params.ransac_iterations, params.ransac_threshold, rng)
    table = (n, d)
    pts = pts[pts @ n - d > params.table_clearance]
    if len(pts) < params.min_points:
        return ObjectCloud.empty("no_object", table)
    pts = voxel_points(pts, params.fine_voxel)  # the depth image over-samples near surfaces
    if len(pts) < params.min_points:
        return ObjectCloud.empty("no_object", table)
    pts = pts[largest_cluster_near(pts, params.cluster_distance, centre, params.merge_distance)]
    pts = pts[remove_statistical_outliers(pts, params.outlier_neighbours, params.outlier_std_ratio)]
    if len(pts) < params.min_points:
        return ObjectCloud.empty("no_object", table)
    normals = estimate_normals(pts, params.normal_neighbours, p_WC)
    p, nrm = downsample_to(pts, normals, params.target_points)
    return ObjectCloud(p, nrm, "ok", table, p_WC)
