"""S1 perception: object cloud extraction (pure pipeline, the LeafSystem, and on the station)."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.perception import PointCloud

from vhdrake import objects
from vhdrake.perception.object_cloud import (
    PerceptionParams,
    downsample_to,
    extract_object_cloud,
    fit_plane_ransac,
    make_point_cloud,
    mask_depth_by_label,
)
from vhdrake.station.wiring import LookAtObject
from vhdrake.systems.sensors.object_cloud_extractor import ObjectCloudExtractor
from vhdrake.systems.sensors.robot_self_filter import RobotSelfFilter

TABLE_Z = 0.85
CAMERA = np.array([0.1, 0.0, 1.6])
BOX_CENTRE = np.array([0.6, 0.0, TABLE_Z + 0.05])
BOX_HALF = np.array([0.03, 0.04, 0.05])


def synthetic_scene(rng, n_table=20000, noise=0.0005):
    """A table plane with a box on it, seen from CAMERA: visible faces only, plus clutter."""
    table = np.column_stack(
        [
            rng.uniform(0.35, 0.95, n_table),
            rng.uniform(-0.5, 0.5, n_table),
            np.full(n_table, TABLE_Z),
        ]
    )
    faces = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            normal = np.zeros(3)
            normal[axis] = sign
            centre = BOX_CENTRE + sign * BOX_HALF[axis] * normal * np.abs(normal)
            if normal @ (CAMERA - centre) <= 0 or (axis == 2 and sign < 0):
                continue  # back faces and the bottom are not seen
            uv = rng.uniform(-1, 1, (4000, 3)) * BOX_HALF
            uv[:, axis] = sign * BOX_HALF[axis]
            faces.append((BOX_CENTRE + uv, np.tile(normal, (4000, 1))))
    box = np.vstack([f[0] for f in faces])
    box_normals = np.vstack([f[1] for f in faces])
    pts = np.vstack([table, box]) + rng.normal(scale=noise, size=(len(table) + len(box), 3))
    clutter = rng.uniform([0.35, -0.5, TABLE_Z + 0.2], [0.95, 0.5, TABLE_Z + 0.3], (5, 3))
    nan = np.full((500, 3), np.nan)
    return np.vstack([pts, clutter, nan]), box, box_normals


def box_distance(p):
    """Unsigned distance of points to the box surface (exact for points near the surface)."""
    q = np.abs(p - BOX_CENTRE) - BOX_HALF
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(np.max(q, axis=1), 0.0)
    return np.abs(outside + inside)


PARAMS = PerceptionParams(crop_lower=[0.35, -0.5, TABLE_Z - 0.03], crop_upper=[0.95, 0.5, 1.25])


def test_pipeline_segments_the_box_with_outward_normals():
    rng = np.random.default_rng(0)
    pts, _, _ = synthetic_scene(rng)
    result = extract_object_cloud(pts, CAMERA, PARAMS)
    assert result.status == "ok"
    assert 90 <= len(result.points) <= 110  # about target_points = 100
    assert np.max(box_distance(result.points)) < 0.004  # no table, no clutter
    n, d = result.table
    assert np.degrees(np.arccos(n[2])) < 0.5 and abs(d - TABLE_Z) < 1e-3
    # Normals face the camera and match the box faces (except at the edges).
    assert np.all(np.einsum("ij,ij->i", result.normals, CAMERA - result.points) > 0)
    q = (result.points - BOX_CENTRE) / BOX_HALF
    face = np.argmax(np.abs(q), axis=1)
    true_n = np.zeros_like(result.points)
    true_n[np.arange(len(q)), face] = np.sign(q[np.arange(len(q)), face])
    angle = np.degrees(np.arccos(np.clip(np.sum(true_n * result.normals, axis=1), -1, 1)))
    assert np.median(angle) < 5.0


def test_empty_and_nan_depth_and_no_object():
    assert extract_object_cloud(np.empty((0, 3)), CAMERA, PARAMS).status == "empty_depth"
    assert extract_object_cloud(np.full((100, 3), np.nan), CAMERA, PARAMS).status == "empty_depth"
    rng = np.random.default_rng(1)
    table = np.column_stack(
        [rng.uniform(0.4, 0.9, 5000), rng.uniform(-0.4, 0.4, 5000), np.full(5000, TABLE_Z)]
    )
    result = extract_object_cloud(table, CAMERA, PARAMS)
    assert result.status == "no_object" and len(result.points) == 0 and result.table is not None


def test_bad_inputs_raise_clear_errors():
    pts, _, _ = synthetic_scene(np.random.default_rng(2), n_table=2000)
    with pytest.raises(ValueError, match="p_WC"):
        extract_object_cloud(pts, [np.nan, 0, 0], PARAMS)
    bad = PerceptionParams(crop_lower=[1, 1, 1], crop_upper=[0, 0, 0])
    with pytest.raises(ValueError, match="crop"):
        extract_object_cloud(pts, CAMERA, bad)
    with pytest.raises(ValueError, match="points"):
        fit_plane_ransac(np.zeros((2, 3)), 10, 0.01, np.random.default_rng(0))


def test_ransac_finds_a_tilted_plane_among_clutter():
    rng = np.random.default_rng(3)
    n_true = np.array([0.1, -0.2, 1.0]) / np.linalg.norm([0.1, -0.2, 1.0])
    u = np.cross(n_true, [1, 0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(n_true, u)
    ab = rng.uniform(-0.3, 0.3, (3000, 2))
    plane = 0.7 * n_true + ab[:, :1] * u + ab[:, 1:] * v + rng.normal(scale=0.001, size=(3000, 3))
    clutter = rng.uniform(-0.3, 0.3, (1000, 3)) + [0, 0, 1.0]
    n, d, inliers = fit_plane_ransac(np.vstack([plane, clutter]), 100, 0.004, rng)
    assert np.degrees(np.arccos(abs(n @ n_true))) < 0.5 and abs(d - 0.7) < 2e-3
    assert inliers[:3000].mean() > 0.95 and inliers[3000:].mean() < 0.1


def test_downsample_hits_the_target_count():
    rng = np.random.default_rng(4)
    p = rng.uniform(0, 0.1, (20000, 3))
    n = np.tile([0, 0, 1.0], (20000, 1))
    for target in (50, 100, 300):
        q, m = downsample_to(p, n, target)
        assert abs(len(q) - target) <= max(2, target // 20) + target // 10
        np.testing.assert_allclose(np.linalg.norm(m, axis=1), 1.0)


def test_extractor_system_alone():
    dut = ObjectCloudExtractor(PARAMS, period=0.1)
    context = dut.CreateDefaultContext()
    assert dut.status_output_port().Eval(context) == "waiting"
    assert dut.object_cloud_output_port().Eval(context).size() == 0
    pts, _, _ = synthetic_scene(np.random.default_rng(5))
    dut.point_cloud_input_port().FixValue(context, make_point_cloud(pts))
    dut.camera_pose_input_port().FixValue(context, RigidTransform(CAMERA))
    dut.ExecuteInitializationEvents(context)
    cloud = dut.object_cloud_output_port().Eval(context)
    assert dut.status_output_port().Eval(context) == "ok"
    assert cloud.has_normals() and 90 <= cloud.size() <= 110
    assert np.max(box_distance(cloud.xyzs().T.astype(float))) < 0.004
    # An empty frame degrades to an empty cloud and a status, not an exception.
    dut.point_cloud_input_port().FixValue(context, PointCloud())
    dut.ExecuteInitializationEvents(context)
    assert dut.status_output_port().Eval(context) == "empty_depth"
    assert dut.object_cloud_output_port().Eval(context).size() == 0
    with pytest.raises(ValueError, match="period"):
        ObjectCloudExtractor(period=-1.0)


def test_on_the_station_the_cloud_lies_on_the_object():
    from vhdrake.station import load_scenario

    scenario = load_scenario(
        text="object:\n  name: cylinder\n  resting: true\n  xy: [0.6, -0.15]\n"
        "camera:\n  enabled: true\n"
    )
    cloud, status, X_WO = LookAtObject(scenario, duration=0.06)
    assert status == "ok"
    p_O = X_WO.inverse().multiply(cloud.points.T).T
    obj = objects.load("cylinder")
    assert len(cloud.points) >= 80
    assert np.max(np.abs(objects.signed_distance(obj, p_O))) < 0.004
    # The depth image comes along: the cloud projects onto pixels whose depth it matches
    # (Drake's pixel centres, camera frame C from head_camera.X_WC).
    view = cloud.view
    assert view is not None and np.allclose(view.camera_position, cloud.viewpoint, atol=1e-5)
    row, col, z = view.project(cloud.points)
    assert np.all(row >= 0)
    assert np.median(np.abs(view.depth[row, col] - z)) < 0.002
    assert not np.any(view.seen_free(cloud.points, margin=0.005))


def test_split_clusters_of_one_object_merge():
    from vhdrake.perception.object_cloud import largest_cluster_near

    rng = np.random.default_rng(0)
    face = np.column_stack([rng.uniform(0.0, 0.1, 600), np.zeros(600), rng.uniform(0, 0.1, 600)])
    top = face[:300] * [1, 0, 0] + [0.0, 0.03, 0.2] + rng.uniform(0, 0.03, (300, 3)) * [0, 1, 0]
    far = face[:300] + [0.5, 0.5, 0.0]
    pts = np.vstack([face, top, far])
    centre = top.mean(axis=0)
    alone = largest_cluster_near(pts, 0.01, centre)
    assert alone.sum() == 300 and alone[600:900].all()
    merged = largest_cluster_near(pts, 0.01, centre, merge=0.05)
    assert merged[:900].all() and not merged[900:].any()


def test_mask_depth_by_label():
    depth = np.full((6, 8, 1), 1.5, dtype=np.float32)
    label = np.zeros((6, 8, 1), dtype=np.int16)
    label[2, 3] = 7  # a robot pixel
    label[5, 7] = 9  # another label, kept
    masked = mask_depth_by_label(depth, label, [7, 8])
    assert masked.shape == depth.shape and masked.dtype == np.float32
    assert np.isnan(masked[2, 3, 0]) and np.sum(np.isnan(masked)) == 1
    assert np.all(depth == 1.5)  # the input is not modified
    grown = mask_depth_by_label(depth[..., 0], label[..., 0], [7], margin=1)
    assert np.array_equal(np.isnan(grown), np.pad(np.ones((3, 3), bool), ((1, 2), (2, 3))))
    assert not np.any(np.isnan(mask_depth_by_label(depth, label, [])))
    with pytest.raises(ValueError, match="label"):
        mask_depth_by_label(depth, label[:5], [7])
    with pytest.raises(ValueError, match="margin"):
        mask_depth_by_label(depth, label, [7], margin=-1)
    # The system: empty depth passes through; a frame without a label image comes out empty.
    from pydrake.systems.sensors import ImageDepth32F, ImageLabel16I

    dut = RobotSelfFilter([7], margin=0)
    context = dut.CreateDefaultContext()
    dut.depth_image_input_port().FixValue(context, ImageDepth32F())
    assert dut.depth_image_output_port().Eval(context).size() == 0
    image, labels = ImageDepth32F(8, 6), ImageLabel16I(8, 6)
    image.mutable_data[:] = depth
    dut.depth_image_input_port().FixValue(context, image)
    dut.label_image_input_port().FixValue(context, ImageLabel16I())
    assert dut.depth_image_output_port().Eval(context).size() == 0
    labels.mutable_data[:] = label
    dut.label_image_input_port().FixValue(context, labels)
    out = dut.depth_image_output_port().Eval(context).data
    np.testing.assert_array_equal(np.isnan(out), label == 7)


def test_on_the_station_the_robot_hand_is_filtered_out():
    """At xy (0.55, -0.25) the right hand (nominal posture) hangs in the camera's view above
    the object: S1 removes its pixels, and the cloud lies on the ball."""
    from vhdrake.station import load_scenario

    scenario = load_scenario(
        text="object:\n  name: 057_racquetball\n  collision: convex_hull\n  resting: true\n"
        "  xy: [0.55, -0.25]\ncamera:\n  enabled: true\n"
    )
    cloud, status, X_WO = LookAtObject(scenario)
    assert status == "ok" and len(cloud.points) >= 80
    p_O = X_WO.inverse().multiply(cloud.points.T).T
    obj = objects.load("057_racquetball", collision="convex_hull")
    assert np.max(np.abs(objects.signed_distance(obj, p_O))) < 0.005
    # The scene does exercise the filter: the robot's pixels it removed saw something (the
    # hand) more than 5 cm from the ball.
    raw, _, _ = LookAtObject(scenario, PerceptionParams(self_filter=False))
    removed = np.isnan(cloud.view.depth) & np.isfinite(raw.view.depth) & (raw.view.depth > 0)
    assert removed.sum() > 500
    v, u = np.nonzero(removed)
    z = raw.view.depth[v, u]
    K, X_WC = raw.view.K, raw.view.X_WC
    p_C = np.stack([(u + 0.5 - K[0, 2]) * z / K[0, 0], (v + 0.5 - K[1, 2]) * z / K[1, 1], z], 1)
    p_W = p_C @ X_WC[:3, :3].T + X_WC[:3, 3]
    p_O = X_WO.inverse().multiply(p_W.T).T
    assert np.mean(np.abs(objects.signed_distance(obj, p_O)) > 0.05) > 0.9
