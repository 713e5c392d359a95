"""FreeSpaceEvidence alone: a wall seen by a camera gives free points in front of it with
positive distances; masked or missing data gives none; bad arguments raise naming them."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.perception import PointCloud
from pydrake.systems.analysis import Simulator
from pydrake.systems.sensors import ImageDepth32F

from vhdrake.perception.object_cloud import make_point_cloud
from vhdrake.systems.sensors.free_space_evidence import FreeSpaceEvidence

W, H, F = 40, 30, 200.0  # px; 5 mm pixels at 1 m
K = np.array([[F, 0, (W - 1) / 2], [0, F, (H - 1) / 2], [0, 0, 1]])
WALL = 1.0  # m, along the optical axis (camera at the origin, C = W)


def _image(depth: np.ndarray) -> ImageDepth32F:
    image = ImageDepth32F(W, H)
    image.mutable_data[:] = depth.reshape(H, W, 1)
    return image


def _patch() -> PointCloud:
    """The object: a 6 cm patch of the wall around the optical axis."""
    g = np.linspace(-0.03, 0.03, 7)
    x, y = np.meshgrid(g, g)
    p = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, WALL)])
    return make_point_cloud(p, np.tile([0.0, 0.0, -1.0], (len(p), 1)))


def _evidence(depth: np.ndarray, cloud: PointCloud, **kw):
    dut = FreeSpaceEvidence(K, stride=1, voxel=0.005, **kw)
    context = dut.CreateDefaultContext()
    dut.depth_image_input_port().FixValue(context, _image(depth))
    dut.camera_pose_input_port().FixValue(context, RigidTransform())
    dut.object_cloud_input_port().FixValue(context, cloud)
    simulator = Simulator(dut, context)
    simulator.Initialize()  # the initialisation event computes and stores the evidence
    return dut, simulator, dut.free_space_output_port().Eval(context)


def test_wall_gives_points_in_front_of_it():
    _, _, (points, distances) = _evidence(np.full((H, W), WALL), _patch())
    assert points.shape[1] == 3 and len(points) == len(distances) > 20
    assert np.all(points[:, 2] < WALL) and np.all(points[:, 2] > WALL - 0.03)
    assert np.all(distances > 0) and np.all(distances <= 0.04 + 1e-12)
    # Each point is its distance along its ray in front of the wall (rays within 3° of the axis).
    assert np.all(WALL - points[:, 2] >= 0.995 * distances)
    # Inside the object's padded box (pad 2 cm).
    assert np.all(np.abs(points[:, :2]) <= 0.05 + 1e-9)


def test_evidence_is_stored_not_recomputed():
    dut, simulator, _ = _evidence(np.full((H, W), WALL), _patch())
    stored = simulator.get_context().get_abstract_state(0).get_value()
    simulator.AdvanceTo(0.2)  # periodic updates with an unchanged cloud: DidNothing
    assert simulator.get_context().get_abstract_state(0).get_value() is stored


def test_masked_or_empty_inputs_give_no_evidence():
    _, _, (p, d) = _evidence(np.full((H, W), np.nan), _patch())  # robot pixels everywhere
    assert p.shape == (0, 3) and d.shape == (0,)
    _, _, (p, d) = _evidence(np.full((H, W), WALL), PointCloud())  # no object yet
    assert p.shape == (0, 3) and d.shape == (0,)
    # The table below floor_z is no evidence about the object.
    _, _, (p, d) = _evidence(np.full((H, W), WALL), _patch(), floor_z=10.0)
    assert len(p) == 0
    dut = FreeSpaceEvidence(K)  # unconnected inputs: nothing, no error
    context = dut.CreateDefaultContext()
    Simulator(dut, context).Initialize()
    assert len(dut.free_space_output_port().Eval(context)[0]) == 0


@pytest.mark.parametrize(
    "kw, name",
    [
        (dict(K=np.eye(2)), "K"),
        (dict(K=np.zeros((3, 3))), "K"),
        (dict(max_range=0.0), "max_range"),
        (dict(floor_z=np.nan), "floor_z"),
        (dict(padding=-0.01), "padding"),
        (dict(stride=0), "stride"),
        (dict(voxel=0.0), "voxel"),
        (dict(period=-1.0), "period"),
    ],
)
def test_bad_arguments_raise_naming_them(kw, name):
    args = dict(K=K) | kw
    with pytest.raises(ValueError, match=name):
        FreeSpaceEvidence(**args)
