"""The whole grasp (S1–S6) in one station diagram: with a rating that knows the true object
(a test stub: P(FC) on the ground-truth mesh), the robot picks the cylinder up, the wrist F/T
verdict agrees with the ground truth, and every mode is logged in order."""

import pytest

from vhdrake.grasping.rating import GroundTruthRater
from vhdrake.station import SCENARIO_DIR, load_scenario
from vhdrake.station.grasp_pipeline import StationGrasping
from vhdrake.systems.supervisors.grasp_status import GraspMode
from vhdrake.systems.supervisors.grasp_supervisor_params import GraspSupervisorParams


def test_pipeline_picks_up_the_cylinder():
    s = load_scenario(SCENARIO_DIR / "grasp_cylinder.yaml")
    probe = StationGrasping(s, num_candidates=10)
    plant = probe.station.plant()
    X_WO = plant.EvalBodyPoseInWorld(
        plant.CreateDefaultContext(), probe.station.info.object_body
    ).GetAsMatrix4()
    mesh = probe.station.info.object_model.mesh.copy()
    mesh.apply_transform(X_WO)
    # Every approach (the robot's top-grasp filter off): the best true grasp is a side grasp.
    oracle = GroundTruthRater(support_z=s.table.top_height)  # the label on the true mesh
    oracle.place(mesh)
    dut = StationGrasping(s, rater=oracle, params=GraspSupervisorParams(top_only=False))
    seen = []
    result = dut.run(num_touches=0, max_time=40.0, monitor=lambda ctx, st: seen.append(st.mode))
    status = result.status
    assert status.mode is GraspMode.DONE, status.reason
    order = [c.entered for c in status.log]
    assert order == [
        GraspMode.TOUCH,  # no touch asked: the TouchSupervisor is done at once
        GraspMode.FUSE,
        GraspMode.PLAN,
        GraspMode.RATE,
        GraspMode.FILTER,
        GraspMode.APPROACH,
        GraspMode.DESCEND,
        GraspMode.GRASP,
        GraspMode.LIFT,
        GraspMode.HOLD,
        GraspMode.DONE,
    ]
    assert seen[-1] is GraspMode.DONE
    assert len(result.candidates) == 500 and len(result.scores) == 500
    assert result.chosen is result.candidates[status.chosen]
    # Ground truth and the robot's own F/T verdict agree: lifted and held.
    assert result.lifted, result.outcome
    assert status.verdict == "held" and status.weight_N > 1.0  # the 0.19 kg cylinder
    assert set(result.sim_s) >= {"plan", "approach", "grasp", "hold"}
    assert result.sim_s["hold"] == pytest.approx(2.0, abs=0.05)
    assert sum(result.sim_s.values()) == pytest.approx(result.sim_time, abs=1e-6)
