"""The open right hand's fingertips of the ARMAR-6 model: the middle one leads, the spheres
sit at the capsule tips in both frames, and the sweep offsets and touching frame follow the
TCP orientation."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from vhdrake.robot import armar6 as A
from vhdrake.robot.fingertips import (
    FINGERTIP_BODIES,
    FINGERTIP_BODY,
    hand_spheres,
    middle_fingertip,
    open_fingertips,
    touch_frame_rotation,
)


@pytest.fixture(scope="module")
def hand():
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    A.add_armar6(plant)
    plant.Finalize()
    return plant, scene_graph, open_fingertips(plant, scene_graph)


def test_the_open_middle_fingertip_leads(hand):
    plant, scene_graph, tips = hand
    assert [t.body for t in tips] == list(FINGERTIP_BODIES)
    middle = middle_fingertip(plant, scene_graph)
    assert middle.body == FINGERTIP_BODY
    np.testing.assert_array_equal(middle.p_GT, tips[1].p_GT)
    for t in tips:
        assert 0.005 < t.radius < 0.015, t
        if t.body != FINGERTIP_BODY:  # ahead along the fingers (G's x) by at least 12 mm
            assert middle.p_GT[0] - t.p_GT[0] >= 0.012, t.body


def test_tips_agree_in_the_body_and_tcp_frames(hand):
    plant, _, tips = hand
    context = plant.CreateDefaultContext()
    for name in A.finger_joint_names("right") + A.thumb_joint_names("right"):
        plant.GetJointByName(name).set_angle(context, 0.0)
    X_WG = plant.GetFrameByName("right_tcp").CalcPoseInWorld(context)
    for t in tips:
        X_WB = plant.GetBodyByName(t.body).body_frame().CalcPoseInWorld(context)
        np.testing.assert_allclose(X_WB.multiply(t.p_BT), X_WG.multiply(t.p_GT), atol=1e-12)


def test_a_body_without_one_capsule_is_refused(hand):
    plant, scene_graph, _ = hand
    with pytest.raises(ValueError, match="HandR_palm: expected one collision capsule, got 0"):
        open_fingertips(plant, scene_graph, ("HandR_palm",))  # a box


def test_sphere_offsets_and_touch_frame_follow_the_tcp(hand):
    _, _, tips = hand
    part = tips[1]
    R_WG = RotationMatrix(RollPitchYaw(0.3, -1.1, 2.0))
    offsets, radii = hand_spheres(tips, part, R_WG)
    assert offsets.shape == (len(tips), 3) and radii.tolist() == [t.radius for t in tips]
    np.testing.assert_array_equal(offsets[1], 0.0)
    for t, offset in zip(tips, offsets, strict=True):
        np.testing.assert_allclose(offset, R_WG.matrix() @ (t.p_GT - part.p_GT), atol=1e-15)
    np.testing.assert_array_equal(hand_spheres(tips, part, R_WG.matrix())[0], offsets)
    R_WF = touch_frame_rotation(R_WG)
    np.testing.assert_allclose(R_WF @ R_WF.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R_WF) == pytest.approx(1.0)
    np.testing.assert_allclose(R_WF[:, 2], -R_WG.col(0))  # +z against the fingers
    np.testing.assert_array_equal(touch_frame_rotation(RigidTransform(R_WG).rotation()), R_WF)
