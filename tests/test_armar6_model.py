"""ARMAR-6 model: parses, matches the published joint table, is collision-free, reaches."""

import numpy as np
import pytest
from pydrake.geometry import SceneGraph
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JointIndex
from pydrake.solvers import Solve

from vhdrake.robot import armar6 as A


def make_plant(posture="nominal"):
    plant = MultibodyPlant(0.0)
    sg = SceneGraph()
    plant.RegisterAsSourceForSceneGraph(sg)
    instance = A.add_armar6(plant, posture=posture)
    plant.Finalize()
    return plant, sg, instance


@pytest.fixture(scope="module")
def model():
    return make_plant()


def test_model_file_is_generated_output():
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "gen", A.MODELS_DIR / "armar6" / "generate_armar6.py"
    )
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    assert (A.MODELS_DIR / "armar6" / "armar6.sdf").read_text() == gen.emit()


def test_joint_names_and_limits_match_design(model):
    plant, _, inst = model
    names = {plant.get_joint(JointIndex(i)).name() for i in range(plant.num_joints())}
    for side in ("left", "right"):
        for name, suffix in zip(A.arm_joint_names(side), A.ARM_JOINT_SUFFIXES, strict=True):
            assert name in names
            j = plant.GetJointByName(name, inst)
            lim = A.ARM_JOINT_LIMITS[suffix]
            lo, hi = j.position_lower_limits()[0], j.position_upper_limits()[0]
            if lim is None:
                assert lo < -1e10 and hi > 1e10, name
            else:
                assert (lo, hi) == pytest.approx(lim, abs=1e-9), name
            assert j.velocity_upper_limits()[0] == pytest.approx(1.71)
        for name in A.finger_joint_names(side) + A.thumb_joint_names(side):
            j = plant.GetJointByName(name, inst)
            assert j.position_lower_limits()[0] == 0.0
            assert j.position_upper_limits()[0] == pytest.approx(np.pi / 2)
    torso = plant.GetJointByName("TorsoJoint", inst)
    assert torso.type_name() == "prismatic"
    assert (torso.position_lower_limits()[0], torso.position_upper_limits()[0]) == (-0.365, 0.0)
    for n, lim in A.NECK_LIMITS.items():
        j = plant.GetJointByName(n, inst)
        assert (j.position_lower_limits()[0], j.position_upper_limits()[0]) == lim
    assert len(A.finger_joint_names()) == 12 and len(A.thumb_joint_names()) == 2
    # 1 torso + 2 neck + 2 x 8 arm + 2 x 14 hand joints.
    assert plant.num_positions() == 1 + 2 + 16 + 28
    # Only torso, neck and arms carry (PD) actuators; the hands are driven by tendon forces.
    assert plant.num_actuators() == 19


def test_masses_inertias_and_segments(model):
    plant, _, inst = model
    ctx = plant.CreateDefaultContext()
    for side in ("left", "right"):
        for name, m in zip(A.arm_joint_names(side), A.ARM_LINK_MASSES, strict=True):
            body = plant.GetBodyByName(f"{name}_link", inst)
            assert body.default_mass() == pytest.approx(m)
            M = body.CalcSpatialInertiaInBodyFrame(ctx)
            assert M.IsPhysicallyValid()
    # Finger segment lengths: the next joint sits at the previous segment's length.
    for f, segs in A.FINGER_SEGMENTS.items():
        for k in (2, 3):
            j = plant.GetJointByName(f"HandR_{f}{k}", inst)
            X = j.frame_on_parent().GetFixedPoseInBodyFrame()
            assert np.linalg.norm(X.translation()) == pytest.approx(segs[k - 2])
    j = plant.GetJointByName("HandR_Thumb2", inst)
    X = j.frame_on_parent().GetFixedPoseInBodyFrame()
    assert np.linalg.norm(X.translation()) == pytest.approx(A.THUMB_SEGMENTS[0])


def test_frames_exist_and_weld(model):
    plant, _, inst = model
    for side in ("left", "right"):
        plant.GetFrameByName(f"{side}_tcp", inst)
        S = plant.GetFrameByName(f"{side}_wrist_ft_sensor", inst)
        weld = plant.GetJointByName(A.weld_joint_name(side), inst)
        assert weld.type_name() == "weld"
        assert weld.child_body().name() == A.palm_body_name(side)
        X_JS = weld.frame_on_child().CalcPose(plant.CreateDefaultContext(), S)
        assert X_JS.IsNearlyIdentity(1e-12)
    plant.GetFrameByName("head_camera", inst)


@pytest.mark.parametrize("posture", ["zero", "nominal"])
def test_no_collisions_in_default_pose(posture):
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    builder = DiagramBuilder()
    plant, sg = AddMultibodyPlantSceneGraph(builder, 0.0)
    A.add_armar6(plant, posture=posture)
    plant.Finalize()
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    qo = sg.get_query_output_port().Eval(sg.GetMyContextFromRoot(ctx))
    pairs = qo.ComputePointPairPenetration()
    inspector = qo.inspector()
    names = [
        (
            inspector.GetName(inspector.GetFrameId(p.id_A)),
            inspector.GetName(inspector.GetFrameId(p.id_B)),
        )
        for p in pairs
    ]
    assert not names, names
    # Not vacuous: the query does see robot geometry (the arm's collision shapes exist).
    assert len(inspector.GetAllGeometryIds()) > 40


def test_right_hand_reaches_table_area_from_nominal(model):
    """Palm-down IK (within 10°, 3 mm) over the whole top of the station's default table
    (2 cm in from its edges), 0.10 m above it; only the right arm moves (torso and neck stay
    at the nominal posture)."""
    from vhdrake.station import TableConfig

    table = TableConfig()
    (cx, cy), (sx, sy, _) = table.center_xy, table.size
    xs = np.linspace(cx - sx / 2 + 0.02, cx + sx / 2 - 0.02, 4)
    ys = np.linspace(cy - sy / 2 + 0.02, cy + sy / 2 - 0.02, 5)
    plant, _, inst = model
    ctx = plant.CreateDefaultContext()
    q_nom = plant.GetPositions(ctx)
    G = plant.GetFrameByName("right_tcp", inst)
    arm = set(A.joint_position_indices(plant, inst, A.arm_joint_names("right")))
    fails = []
    for x in xs:
        for y in ys:
            p = np.array([x, y, table.top_height + 0.10])
            ik = InverseKinematics(plant, ctx)
            q = ik.q()
            prog = ik.prog()
            ik.AddPositionConstraint(G, [0, 0, 0], plant.world_frame(), p - 0.003, p + 0.003)
            ik.AddAngleBetweenVectorsConstraint(
                plant.world_frame(), [0, 0, -1], G, [0, 0, 1], 0.0, np.radians(10)
            )
            for i in range(plant.num_positions()):
                if i not in arm:
                    prog.AddBoundingBoxConstraint(q_nom[i], q_nom[i], q[i])
            prog.AddQuadraticErrorCost(np.eye(len(q)), q_nom, q)
            prog.SetInitialGuess(q, q_nom)
            if not Solve(prog).is_success():
                fails.append((x, y))
    assert not fails, f"unreachable table points: {fails}"


def test_default_weld_faces_world_x(model):
    plant, _, inst = model
    X_WP = plant.GetFrameByName("platform", inst).CalcPoseInWorld(plant.CreateDefaultContext())
    assert isinstance(X_WP, RigidTransform)
    # Model y (forward) maps to world +x.
    assert X_WP.rotation().matrix()[:, 1] == pytest.approx([1, 0, 0], abs=1e-12)


def test_elbow_and_forearm_constants_match_the_model():
    """A.UPPER_ARM_RADIUS and A.FOREARM_CAPSULE (the reach IK keeps them above the table) are
    the collision capsules of the generated model."""
    from vhdrake.grasping.hand import _generator

    links = {link.name: link for link in _generator().build()[0]}

    def capsule(name):
        (geo,) = [g for g in links[name].geos if g.collide and g.kind == "capsule"]
        return geo

    upper = capsule("ArmR4_Sho3_link")
    assert upper.size[0] == pytest.approx(A.UPPER_ARM_RADIUS)
    forearm = capsule("ArmR6_Elb2_link")
    radius, z0, z1 = A.FOREARM_CAPSULE
    assert forearm.size[0] == pytest.approx(radius)
    assert forearm.xyz[2] - forearm.size[1] / 2 == pytest.approx(z0, abs=1e-3)
    assert forearm.xyz[2] + forearm.size[1] / 2 == pytest.approx(z1, abs=1e-3)
    assert np.allclose(forearm.xyz[:2], 0.0) and np.allclose(forearm.rpy, 0.0)  # on z


def test_head_box_matches_the_model():
    """A.HEAD_BOX (the reach IK keeps the arm out of it) is the head's collision box."""
    from vhdrake.grasping.hand import _generator

    links = {link.name: link for link in _generator().build()[0]}
    (box,) = [g for g in links["Neck_2_Pitch_link"].geos if g.collide and g.kind == "box"]
    centre, size = A.HEAD_BOX
    assert box.xyz == pytest.approx(centre) and box.size == pytest.approx(size)
    assert np.allclose(box.rpy, 0.0)
