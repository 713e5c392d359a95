"""The grasp (S3–S6) systems on their own: GraspRating, the RobustnessRater, the arm's
full-pose IK, the ground-truth lift judge, and the GraspSupervisor's modes with fixed inputs
(a Simulator on the supervisor alone)."""

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from vhdrake.control.grasp_trajectory import COORDINATED_KEY_POINTS, grasp_trajectory_at
from vhdrake.control.motion_profile import trapezoid_duration, trapezoid_travel
from vhdrake.control.reach import RightArmReach, backed_off
from vhdrake.grasping.candidates import PlannerParams, plan_candidates
from vhdrake.grasping.hand import HandModel
from vhdrake.grasping.quality import force_closure_labels
from vhdrake.grasping.rating import (
    EpsilonRater,
    GroundTruthRater,
    RobustnessRater,
    envelope_first,
)
from vhdrake.grasping.sdf import MeshSdf
from vhdrake.robot import armar6 as A
from vhdrake.robot.fingertips import middle_fingertip
from vhdrake.station.lift_judge import LIFT_HEIGHT, judge_lift
from vhdrake.surface.estimate import GpisEstimate, GpisParams, estimate_surface
from vhdrake.surface.gpis import fibonacci_sphere
from vhdrake.systems.planners.grasp_rating import GraspRating
from vhdrake.systems.supervisors.grasp_status import GraspMode, GraspStatus
from vhdrake.systems.supervisors.grasp_supervisor import GraspSupervisor
from vhdrake.systems.supervisors.grasp_supervisor_params import GraspSupervisorParams
from vhdrake.systems.supervisors.touch_status import SupervisorStatus

TABLE_Z = 0.85
CENTRE = np.array([0.62, -0.2, TABLE_Z + 0.05])


@pytest.fixture(scope="module")
def ball():
    """A GPIS estimate of a 7 cm ball resting on the table and 30 candidates on it."""
    n = fibonacci_sphere(60)
    est = estimate_surface(
        CENTRE + 0.035 * n, n, np.zeros((0, 3)), np.zeros((0, 3)), GpisParams(mesh_resolution=24)
    )
    cands = plan_candidates(est.mesh, PlannerParams(num_candidates=30), HandModel(), 0)
    return est, cands


@pytest.fixture(scope="module")
def robot():
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    A.add_armar6(plant)
    plant.Finalize()
    part = middle_fingertip(plant, scene_graph)
    reach = RightArmReach(SimpleNamespace(posture="nominal", joint_positions={}), part, TABLE_Z)
    return plant, reach


def test_rating_system_scores_with_its_rater(ball):
    est, cands = ball
    dut = GraspRating()
    assert dut.rater.name == "epsilon"
    ctx = dut.CreateDefaultContext()
    dut.candidates_input_port().FixValue(ctx, AbstractValue.Make(list(cands)))
    dut.estimate_input_port().FixValue(ctx, AbstractValue.Make(est))
    np.testing.assert_array_equal(dut.scores_output_port().Eval(ctx), EpsilonRater()(est, cands))
    dut.candidates_input_port().FixValue(ctx, AbstractValue.Make([]))
    assert dut.scores_output_port().Eval(ctx).shape == (0,)


def test_rating_system_rejects_bad_raters_and_bad_scores(ball):
    est, cands = ball
    with pytest.raises(ValueError, match="rater: expected a GraspRater"):
        GraspRating(rater=lambda e, c: np.zeros(len(c)))

    class NaNRater:
        name = "nan"

        def __call__(self, estimate, candidates):
            return np.full(len(candidates), np.nan)

    dut = GraspRating(NaNRater())
    ctx = dut.CreateDefaultContext()
    dut.candidates_input_port().FixValue(ctx, AbstractValue.Make(list(cands)))
    dut.estimate_input_port().FixValue(ctx, AbstractValue.Make(est))
    with pytest.raises(ValueError, match="rater 'nan': expected 30 finite scores"):
        dut.scores_output_port().Eval(ctx)


def _labels_on_estimate(rater, est, cands):
    """(P(FC), P(FC_env)) of ``cands`` on the estimate's mesh, as the rater (8 samples, seed 4)
    should compute them."""
    return force_closure_labels(
        rater.hand,
        MeshSdf.from_mesh(est.mesh),
        np.stack([c.X_WT for c in cands]),
        8,
        rng=4,
        preshape=np.stack([c.preshape_tendon for c in cands]),
        support=rater.support,
    )


def test_robustness_rater_is_pfc_on_the_estimate(ball):
    est, cands = ball
    rater = RobustnessRater(support_z=TABLE_Z, n_samples=8, seed=4)
    scores = rater(est, cands)
    pfc, _ = _labels_on_estimate(rater, est, cands)
    eps = np.array([c.epsilon for c in cands])
    np.testing.assert_allclose(scores, pfc + 1e-3 * eps)
    assert np.all((scores >= 0) & (scores <= 1.001)) and np.ptp(pfc) > 0
    np.testing.assert_array_equal(rater(est, cands), scores)  # seeded
    with pytest.raises(ValueError, match="expected a mesh"):
        rater(GpisEstimate(), cands)
    with pytest.raises(ValueError, match="n_samples"):
        RobustnessRater(n_samples=0)


def test_enveloping_robustness_rater_is_pfc_env_on_the_estimate(ball):
    est, cands = ball
    rater = RobustnessRater(support_z=TABLE_Z, n_samples=8, seed=4, label="pfc_env")
    assert rater.name == "robust_env" and RobustnessRater().name == "robust"
    pfc, pfc_env = _labels_on_estimate(rater, est, cands)
    eps = np.array([c.epsilon for c in cands])
    np.testing.assert_allclose(rater(est, cands), pfc_env + 1e-3 * eps)
    assert np.all(pfc_env <= pfc) and np.any(pfc_env > 0)
    both = RobustnessRater(support_z=TABLE_Z, n_samples=8, seed=4, label="env_first")
    assert both.name == "robust_env_first"
    np.testing.assert_allclose(both(est, cands), envelope_first(pfc, pfc_env) + 1e-3 * eps)
    with pytest.raises(ValueError, match="label: expected one of"):
        RobustnessRater(label="env")


def test_ground_truth_rater_is_the_label_on_the_placed_mesh(ball):
    """The oracle closes the hand on the mesh it was placed on, whatever the estimate: placed
    on the estimate's own mesh it equals RobustnessRater; on another mesh it differs."""
    est, cands = ball
    kw = dict(support_z=TABLE_Z, n_samples=8, seed=4, label="pfc_env")
    oracle = GroundTruthRater(**kw)
    assert oracle.name == "oracle_env" and GroundTruthRater().name == "oracle"
    with pytest.raises(ValueError, match="no true mesh placed"):
        oracle(est, cands)
    oracle.place(est.mesh)
    np.testing.assert_array_equal(oracle(est, cands), RobustnessRater(**kw)(est, cands))
    bigger = est.mesh.copy()
    bigger.apply_translation(-CENTRE)
    bigger.apply_scale(1.3)
    bigger.apply_translation(CENTRE)
    oracle.place(bigger)
    assert not np.allclose(oracle(est, cands), RobustnessRater(**kw)(est, cands))


def test_full_pose_ik(robot):
    _, reach = robot
    X = RigidTransform(RotationMatrix.MakeXRotation(np.pi), [0.6, -0.2, TABLE_Z + 0.12])
    q = reach.solve_tcp(X)
    assert q is not None
    X_q = reach.pose(q)
    assert np.linalg.norm(X_q.translation() - X.translation()) <= np.sqrt(3) * 2e-3 + 1e-6
    R = X_q.rotation().inverse().multiply(X.rotation())
    assert np.arccos(np.clip((np.trace(R.matrix()) - 1) / 2, -1, 1)) <= 0.02 + 1e-6
    lower, upper = reach.arm_limits
    assert np.all(q >= lower - 1e-6) and np.all(q <= upper + 1e-6)
    assert reach.solve_tcp(RigidTransform([1.8, -0.2, 1.0])) is None  # out of reach


def test_full_pose_ik_keeps_the_arm_away_from_the_head():
    """The arm configuration with which the station's Cartesian controller reached a grasp
    pose in bench_execution (training screwdriver) with the upper arm against the head, which
    the wrist F/T felt as contact: its clearance is under 1 cm; IK without the head check
    reaches the pose 1.4 cm from the head, with it 5 cm or more away or not at all."""
    torso = SimpleNamespace(posture="nominal", joint_positions={"TorsoJoint": -0.1})
    part = None  # solve_tcp and head_clearance do not use the touching part
    reach = RightArmReach(torso, part, TABLE_Z)
    loose = RightArmReach(torso, part, TABLE_Z, head_margin=-np.inf)
    q_station = [0.0768, -2.2855, -0.1693, 2.5762, 1.6437, -1.3676, -0.2583, -1.3872]
    assert reach.head_clearance(q_station) < 0.01
    assert reach.head_clearance(reach.q_nominal) > 0.2
    X = reach.pose(q_station)
    q_loose = loose.solve_tcp(X)
    assert q_loose is not None and reach.head_clearance(q_loose) < 0.05
    q = reach.solve_tcp(X)
    assert q is None or reach.head_clearance(q) >= 0.05


@pytest.mark.parametrize(
    "quaternion, reachable",
    [((-0.2274, 0.7725, 0.3066, 0.5076), False), ((-0.5826, 0.783, -0.2093, 0.0605), True)],
)
def test_full_pose_ik_keeps_the_forearm_out_of_the_table(robot, quaternion, reachable):
    """Two grasp poses 5 cm above the table that IK without the table reaches with the
    forearm in it (22 and 3 cm deep): with the table the first has no solution, the second
    one with the forearm above it."""
    _, reach = robot
    free = RightArmReach(
        SimpleNamespace(posture="nominal", joint_positions={}), reach.touching_part
    )
    q_unit = np.asarray(quaternion) / np.linalg.norm(quaternion)
    X = RigidTransform(RotationMatrix(Quaternion(q_unit)), [0.62, -0.2, TABLE_Z + 0.05])
    q_free = free.solve_tcp(X)
    assert q_free is not None and reach.arm_clearance(q_free) < 0.0
    q = reach.solve_tcp(X)
    if reachable:
        assert q is not None and reach.arm_clearance(q) >= 0.02 - 1e-6  # table_margin
    else:
        assert q is None
    with pytest.raises(ValueError, match="no table"):
        free.arm_clearance(q_free)
    with pytest.raises(ValueError, match="q_arm: expected 8"):
        reach.arm_clearance(np.zeros(3))


def test_judge_lift():
    assert judge_lift(LIFT_HEIGHT + 0.01, 0.0, True) == (True, "lifted 6.0 cm")
    lifted, why = judge_lift(0.02, 0.0, True)
    assert not lifted and "2.0 cm above the table" in why
    lifted, why = judge_lift(0.08, 0.03, True)
    assert not lifted and "slipped 3.0 cm" in why
    assert judge_lift(0.08, 0.0, False) == (False, "no hand contact")


def _supervisor(plant, reach, est, cands, scores, **params):
    """The supervisor alone in a Simulator, every input fixed (the arm 'at' the nominal TCP
    pose, no contacts, the wrench constant); ``params``: GraspSupervisorParams fields."""
    dut = GraspSupervisor(plant, reach, GraspSupervisorParams(move_timeout=0.5, **params))
    sim = Simulator(dut)
    ctx = sim.get_mutable_context()
    pctx = plant.CreateDefaultContext()
    poses = plant.get_body_poses_output_port().Eval(pctx)
    fix = {
        "touch_status": SupervisorStatus(mode="look"),
        "touch_X_WG": RigidTransform([0.1, 0.2, 0.3]),
        "estimate": est,
        "contacts": [],
        "candidates": list(cands),
        "planner_status": "no estimate",
        "scores": np.asarray(scores, float),
        "trajectory_X_WG": RigidTransform(),
        "body_poses": poses,
    }
    for name, value in fix.items():
        dut.GetInputPort(name).FixValue(ctx, AbstractValue.Make(value))
    for name in ("trajectory_finger", "trajectory_thumb", "trajectory_done"):
        dut.GetInputPort(name).FixValue(ctx, [0.0])
    dut.GetInputPort("wrench").FixValue(ctx, np.zeros(6))
    dut.GetInputPort("plant_state").FixValue(
        ctx, np.concatenate([plant.GetPositions(pctx), np.zeros(plant.num_velocities())])
    )
    return dut, sim, ctx


def test_supervisor_sequences_s1_to_the_approach(robot, ball):
    plant, reach = robot
    est, cands = ball
    # Candidate 0 is made reachable (a top grasp above the ball, the hand turned as in the
    # nominal posture); the better-scored ones are far out.
    R_top = reach.pose(reach.q_nominal).rotation()
    reachable = RigidTransform(R_top, CENTRE + [0, 0, 0.1])
    far = RigidTransform(RotationMatrix.MakeXRotation(np.pi), [1.9, -0.2, 1.0])
    cands = [replace(cands[0], X_WT=reachable.GetAsMatrix4())] + [
        replace(c, X_WT=far.GetAsMatrix4()) for c in cands[1:4]
    ]
    dut, sim, ctx = _supervisor(plant, reach, est, cands, [0.1, 0.9, 0.5, 0.4])

    def status() -> GraspStatus:
        return dut.status_output_port().Eval(ctx)

    sim.AdvanceTo(0.05)
    assert status().mode is GraspMode.LOOK
    # Before a candidate is chosen the arm follows the TouchSupervisor, the hand is open.
    assert (
        dut.X_WG_desired_output_port().Eval(ctx).IsExactlyEqualTo(RigidTransform([0.1, 0.2, 0.3]))
    )
    assert list(dut.GetOutputPort("finger_command").Eval(ctx)) == [0.0]
    assert dut.GetOutputPort("estimate_to_plan").Eval(ctx).is_empty
    dut.GetInputPort("touch_status").FixValue(
        ctx, AbstractValue.Make(SupervisorStatus(mode="plan"))
    )
    sim.AdvanceTo(0.1)
    assert status().mode is GraspMode.TOUCH
    done = SupervisorStatus(mode="done", reason="touches done")
    dut.GetInputPort("touch_status").FixValue(ctx, AbstractValue.Make(done))
    sim.AdvanceTo(0.2)
    assert status().mode is GraspMode.PLAN  # FUSE latched the estimate at once
    assert dut.GetOutputPort("estimate_to_plan").Eval(ctx) is est
    dut.GetInputPort("planner_status").FixValue(ctx, AbstractValue.Make("ok"))
    sim.AdvanceTo(0.5)
    s = status()
    assert s.mode is GraspMode.APPROACH
    assert s.order == (1, 2, 3, 0) and s.tried == (1, 2, 3)  # the far ones failed IK
    assert s.chosen == 0 and s.X_grasp.IsExactlyEqualTo(reachable)
    X_start = grasp_trajectory_at(COORDINATED_KEY_POINTS, reachable, 0.0).X_WD
    assert s.X_pre.IsNearlyEqualTo(backed_off(X_start, 0.09), 1e-12)
    # The pre-shape is held and offered to the trajectory, and the approach starts upwards.
    pre = cands[0].preshape_tendon
    assert list(dut.GetOutputPort("grasp_preshape").Eval(ctx)) == list(pre)
    assert s.pitch_scale == 1.0 and dut.GetOutputPort("grasp_pitch_scale").Eval(ctx)[0] == 1.0
    assert dut.GetOutputPort("thumb_command").Eval(ctx)[0] == pre[1]
    X = dut.X_WG_desired_output_port().Eval(ctx)
    assert X.IsExactlyEqualTo(s.waypoints[0]) and s.waypoints[-1].IsExactlyEqualTo(s.X_pre)
    assert dut.GetOutputPort("grasp_start").Eval(ctx)[0] == 0.0
    # The arm never gets there (its measured pose is fixed): the candidate is given up, no
    # other is reachable, and the supervisor ends without a grasp.
    sim.AdvanceTo(1.5)
    s = status()
    assert s.mode is GraspMode.DONE and s.verdict == "failed"
    assert s.tried == (1, 2, 3, 0) and "no reachable candidate" in s.reason
    modes = [c.entered for c in s.log]
    assert modes[:6] == [
        GraspMode.TOUCH,
        GraspMode.FUSE,
        GraspMode.PLAN,
        GraspMode.RATE,
        GraspMode.FILTER,
        GraspMode.APPROACH,
    ]
    assert "not reached" in s.log[-2].note
    durations = s.durations(ctx.get_time())
    assert sum(durations.values()) == pytest.approx(ctx.get_time())


def test_supervisor_keeps_only_top_grasps_by_default(robot, ball):
    plant, reach = robot
    est, cands = ball
    side = RigidTransform(RotationMatrix.MakeYRotation(np.pi / 2), CENTRE + [-0.1, 0, 0])
    top = RigidTransform(reach.pose(reach.q_nominal).rotation(), CENTRE + [0, 0, 0.1])
    cands = [
        replace(cands[0], X_WT=side.GetAsMatrix4()),
        replace(cands[1], X_WT=top.GetAsMatrix4()),
    ]
    dut, sim, ctx = _supervisor(plant, reach, est, cands, [0.9, 0.1])
    dut.GetInputPort("touch_status").FixValue(
        ctx, AbstractValue.Make(SupervisorStatus(mode="done"))
    )
    dut.GetInputPort("planner_status").FixValue(ctx, AbstractValue.Make("ok"))
    sim.AdvanceTo(0.3)
    s = dut.status_output_port().Eval(ctx)
    assert s.order == (1,) and s.chosen == 1  # the better side grasp is not offered
    assert "1 top grasps" in next(c.note for c in s.log if c.entered is GraspMode.FILTER)


def test_supervisor_drops_grasps_near_straight_down_with_min_tilt(robot, ball):
    plant, reach = robot
    est, cands = ball
    R = reach.pose(reach.q_nominal).rotation() @ RotationMatrix.MakeXRotation(np.radians(20))
    top = RigidTransform(R, CENTRE + [0, 0, 0.1])
    tilt = np.degrees(np.arccos(-top.rotation().col(2)[2]))  # its approach from down, deg
    assert 15.0 < tilt < 25.0
    down = RigidTransform(RotationMatrix(np.diag([1.0, -1.0, -1.0])), CENTRE + [0, 0, 0.1])
    cands = [
        replace(cands[0], X_WT=down.GetAsMatrix4()),
        replace(cands[1], X_WT=top.GetAsMatrix4()),
    ]
    for min_tilt, order in ((None, (0, 1)), (tilt - 2.0, (1,)), (tilt + 2.0, ())):
        dut, sim, ctx = _supervisor(plant, reach, est, cands, [0.9, 0.1], min_tilt=min_tilt)
        dut.GetInputPort("touch_status").FixValue(
            ctx, AbstractValue.Make(SupervisorStatus(mode="done"))
        )
        dut.GetInputPort("planner_status").FixValue(ctx, AbstractValue.Make("ok"))
        sim.AdvanceTo(0.3)
        assert dut.status_output_port().Eval(ctx).order == order
    with pytest.raises(ValueError, match="min_tilt"):
        GraspSupervisorParams(min_tilt=90.0)


def test_supervisor_fails_clearly_without_candidates(robot, ball):
    plant, reach = robot
    est, _ = ball
    dut, sim, ctx = _supervisor(plant, reach, est, [], [])
    dut.GetInputPort("touch_status").FixValue(
        ctx, AbstractValue.Make(SupervisorStatus(mode="done"))
    )
    dut.GetInputPort("planner_status").FixValue(ctx, AbstractValue.Make("no candidates"))
    sim.AdvanceTo(0.2)
    s = dut.status_output_port().Eval(ctx)
    assert s.mode is GraspMode.DONE and s.verdict == "failed"
    assert s.reason == "planner: no candidates"


def test_supervisor_params_are_checked():
    with pytest.raises(ValueError, match="descend_speed"):
        GraspSupervisorParams(descend_speed=0.0)
    with pytest.raises(ValueError, match="max_ik_candidates"):
        GraspSupervisorParams(max_ik_candidates=0)
    with pytest.raises(ValueError, match="descend_to_contact"):
        GraspSupervisorParams(descend_to_contact=-0.01)
    for bad in ((), [1.0], (1.0, 1.5), (0.5, "none")):
        with pytest.raises(ValueError, match="pitch_scales"):
            GraspSupervisorParams(pitch_scales=bad)


@pytest.mark.parametrize(
    ("to_contact", "contact_after", "shift"),
    [
        # Today's rule: a contact 3 cm before the start pose starts the trajectory there.
        (None, 0.09 - 0.03, -0.03),
        (None, None, 0.0),  # no contact: the grasp stays where it was planned
        # Descending to contact: the grasp moves to where the open hand felt it, 1 cm past
        # the planned grasp pose (the start pose lies the trajectory's 4 cm advance before it).
        (0.02, 0.09 + 0.04 + 0.01, 0.01),
        (0.02, 0.09 + 0.04 - 0.03, -0.03),  # … or 3 cm before it
        (0.02, None, 0.02),  # no contact: the descent's end, 2 cm past the grasp pose
    ],
)
def test_descent_moves_the_grasp_to_the_felt_contact(robot, ball, to_contact, contact_after, shift):
    plant, reach = robot
    est, cands = ball
    X_grasp = RigidTransform(reach.pose(reach.q_nominal).rotation(), CENTRE + [0, 0, 0.1])
    dut, sim, ctx = _supervisor(plant, reach, est, cands[:1], [1.0], descend_to_contact=to_contact)
    X_start = grasp_trajectory_at(COORDINATED_KEY_POINTS, X_grasp, 0.0).X_WD
    u = X_start.rotation().col(2)  # the descent's direction
    X_end = backed_off(X_start, -(0.0 if to_contact is None else 0.04 + to_contact))
    state = GraspStatus(
        mode=GraspMode.DESCEND,
        chosen=0,
        X_grasp=X_grasp,
        X_pre=backed_off(X_start, 0.09),
        X_descent=X_end,
        F_free=np.zeros(3),
        t_mode=0.0,
    )
    ctx.get_mutable_abstract_state(0).set_value(state)
    p = GraspSupervisorParams()
    length = 0.09 if to_contact is None else 0.09 + 0.04 + to_contact
    t = np.linspace(0.0, trapezoid_duration(length, p.descend_speed, p.descend_accel), 4001)
    travel = [trapezoid_travel(x, length, p.descend_speed, p.descend_accel) for x in t]
    if contact_after is not None:
        sim.AdvanceTo(t[np.searchsorted(travel, contact_after)] - 1e-3)
        assert dut.status_output_port().Eval(ctx).mode is GraspMode.DESCEND
        dut.GetInputPort("wrench").FixValue(ctx, [0.0, 0.0, 5.0, 0.0, 0.0, 0.0])  # ΔF 5 N
    else:  # a 20 ms jolt of the arm is not a contact
        sim.AdvanceTo(0.5)
        dut.GetInputPort("wrench").FixValue(ctx, [0.0, 0.0, 6.0, 0.0, 0.0, 0.0])
        sim.AdvanceTo(0.52)
        dut.GetInputPort("wrench").FixValue(ctx, np.zeros(6))
    sim.AdvanceTo(t[-1] + 1.5)  # past the descent and its timeout
    s = dut.status_output_port().Eval(ctx)
    entered = next(c for c in s.log if c.entered is GraspMode.GRASP)
    assert ("contact felt" in entered.note) == (contact_after is not None)
    moved = s.X_grasp.translation() - X_grasp.translation()
    np.testing.assert_allclose(moved, shift * u, atol=p.descend_speed * 0.01 + 1e-9)  # 1 update
    np.testing.assert_allclose(s.X_grasp.rotation().matrix(), X_grasp.rotation().matrix())


def test_a_footprint_grasp_descends_through_the_felt_contact(robot, ball):
    """The open thumb of a footprint grasp lands on the object's top by design: a contact
    during its descent neither stops it nor moves the grasp (the same contact stops the
    descent of any other candidate 3 cm early, the test above)."""
    plant, reach = robot
    est, cands = ball
    footprint = replace(cands[0], planner="footprint")
    X_grasp = RigidTransform(reach.pose(reach.q_nominal).rotation(), CENTRE + [0, 0, 0.1])
    dut, sim, ctx = _supervisor(plant, reach, est, [footprint], [1.0])
    X_start = grasp_trajectory_at(COORDINATED_KEY_POINTS, X_grasp, 0.0).X_WD
    state = GraspStatus(
        mode=GraspMode.DESCEND,
        chosen=0,
        X_grasp=X_grasp,
        X_pre=backed_off(X_start, 0.09),
        X_descent=X_start,
        F_free=np.zeros(3),
        t_mode=0.0,
    )
    ctx.get_mutable_abstract_state(0).set_value(state)
    p = GraspSupervisorParams()
    duration = trapezoid_duration(0.09, p.descend_speed, p.descend_accel)
    sim.AdvanceTo(0.5 * duration)
    dut.GetInputPort("wrench").FixValue(ctx, [0.0, 0.0, 5.0, 0.0, 0.0, 0.0])  # ΔF 5 N
    sim.AdvanceTo(duration + 1.5)
    s = dut.status_output_port().Eval(ctx)
    entered = next(c for c in s.log if c.entered is GraspMode.GRASP)
    assert "contact felt" not in entered.note and entered.time > duration - 1e-6
    np.testing.assert_allclose(s.X_grasp.GetAsMatrix4(), X_grasp.GetAsMatrix4())


@pytest.mark.parametrize(("gain", "verdict"), [(0.5, "dropped"), (3.0, "held"), (700.0, "failed")])
def test_hold_weighs_the_object_and_refuses_a_wedged_hand(robot, ball, gain, verdict):
    """After the hold the F/T's gain over the open hand is the verdict: under min_weight
    "dropped", above it "held", and above max_weight (the hand pushing on the table, as seen
    with 580–770 N) no weight at all: "failed"."""
    plant, reach = robot
    est, cands = ball
    dut, sim, ctx = _supervisor(plant, reach, est, cands[:1], [1.0])
    X = reach.pose(reach.q_nominal)
    state = GraspStatus(
        mode=GraspMode.HOLD, chosen=0, X_grasp=X, F_free=np.array([0.0, 0.0, 7.0]), t_mode=0.0
    )
    ctx.get_mutable_abstract_state(0).set_value(state)
    dut.GetInputPort("wrench").FixValue(ctx, [0.0, 0.0, 7.0 + gain, 0.0, 0.0, 0.0])
    dut.GetInputPort("hand_tendon_state").FixValue(ctx, [1.0, 1.0, 0.999, 1.0])  # empty hand
    sim.AdvanceTo(GraspSupervisorParams().hold_time + 0.2)
    s = dut.status_output_port().Eval(ctx)
    assert s.mode is GraspMode.DONE and s.verdict == verdict
    assert s.weight_N == pytest.approx(gain)
    assert s.hand_closure == (1.0, 0.999)  # finger and thumb closure after the hold
    assert s.log[-1].note.endswith("closure 1.00/1.00")
    with pytest.raises(ValueError, match="max_weight"):
        GraspSupervisorParams(min_weight=2.0, max_weight=1.5)


def test_hold_verdict_counts_a_hand_closed_on_something_as_held():
    """A light object (below min_weight) in the hand stops a digit short of full closure: held;
    a hand closed on nothing (closure 1) is dropped; a wedged hand fails whatever the closure;
    without the closure (or with max_held_closure None) the weight alone decides; a NaN state
    (a diverged simulation) fails."""
    p = GraspSupervisorParams()
    assert p.hold_verdict(0.6, (0.92, 0.62))[0] == "held"
    assert "closed on something" in p.hold_verdict(0.6, (0.92, 0.62))[1]
    assert p.hold_verdict(0.6, (1.0, 1.0)) == ("dropped", "dropped")
    assert p.hold_verdict(0.6) == ("dropped", "dropped")
    assert p.hold_verdict(700.0, (0.5, 0.5))[0] == "failed"
    assert p.hold_verdict(3.0, (1.0, 1.0))[0] == "held"
    # a diverged simulation is no drop
    assert p.hold_verdict(0.6, (np.nan, 1.0))[0] == "failed"
    assert "diverged" in p.hold_verdict(np.nan)[1]
    assert GraspSupervisorParams(max_held_closure=None).hold_verdict(0.6, (0.5, 0.5))[0] == (
        "dropped"
    )
    for bad in (0.0, 1.5, "high"):
        with pytest.raises(ValueError, match="max_held_closure"):
            GraspSupervisorParams(max_held_closure=bad)
