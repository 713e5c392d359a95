"""Label validity: one given grasp executed with physics (GraspExecution), the stratified
candidate sample, the summary figures and the benchmark app."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vhdrake.experiments.label_validity import (
    PFC_BINS,
    contact_agreement,
    stratified_sample,
    summarize,
)
from vhdrake.experiments.tasks import LabelTask
from vhdrake.station import SCENARIO_DIR, load_scenario
from vhdrake.station.grasp_execution import EXECUTION_FAILURES, GraspExecution

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def cylinder_execution():
    return GraspExecution(load_scenario(SCENARIO_DIR / "grasp_cylinder.yaml"))


def _world_grasp(ex, X_OT):
    """The TCP pose X_OT (4, 4) in the object frame as a grasp pose in W."""
    plant = ex.station.plant()
    X_WO = plant.EvalBodyPoseInWorld(plant.CreateDefaultContext(), ex.station.info.object_body)
    return X_WO.GetAsMatrix4() @ X_OT


def test_good_side_grasp_lifts_the_cylinder(cylinder_execution, cylinder_side_grasp):
    ex = cylinder_execution
    r = ex.run(_world_grasp(ex, cylinder_side_grasp), (0.0, 0.0))
    assert r.lifted and r.failure == "none", r
    assert r.reach_error_m < 0.01 and r.shift_before_close_m < 0.005 and r.rise_m > 0.08
    assert r.sim_time == pytest.approx(0.5 + 4.5 + 1.0 + 1.0, abs=0.02)
    assert r.to_dict()["lifted"] is True
    # Closed at the grasp pose, fingers hold the cylinder against the thumb or the palm.
    touching = set(r.contacts)
    assert touching & {"index3", "middle3", "ring3", "pinky3", "index2", "middle2", "ring2"}
    assert touching & {"thumb1", "thumb2", "palm"}, r.contacts
    assert all(f > 0.0 for f in r.contacts.values()) and sum(r.contacts.values()) > 1.0


def test_grasp_beside_the_object_lifts_nothing(cylinder_execution, cylinder_side_grasp):
    """The same grasp 15 cm to the side: the hand closes on air and lifts without it."""
    ex = cylinder_execution
    X = _world_grasp(ex, cylinder_side_grasp)
    X[1, 3] += 0.15
    r = ex.run(X, (0.0, 0.0))
    assert not r.lifted and r.failure == "not grasped" and r.rise_m < 0.005, r
    assert r.contacts == {}


def test_unreachable_grasp_is_not_simulated(cylinder_execution, cylinder_side_grasp):
    ex = cylinder_execution
    X = _world_grasp(ex, cylinder_side_grasp)
    X[:3, 3] += [1.5, -1.0, 0.0]  # far outside the arm's reach
    assert ex.arm_positions(X) is None
    r = ex.run(X, (0.0, 0.0))
    assert r.failure == "unreachable" and r.sim_time == 0.0 and not r.lifted


def test_stratified_sample_covers_every_label_range():
    pfc = np.array([0.0, 0.1, 0.3, 0.6, 0.9, 1.0, 1.0, 0.0, 0.95])
    reachable = np.ones(len(pfc), bool)
    reachable[4] = False
    pick = stratified_sample(pfc, reachable, 4, np.random.default_rng(0))
    assert len(pick) == 4 and 4 not in pick
    strata = {int(np.searchsorted(PFC_BINS, pfc[i], side="right")) - 1 for i in pick}
    assert strata == {0, 1, 2, 3}  # one per stratum before any stratum gets a second
    everything = stratified_sample(pfc, reachable, 100, np.random.default_rng(0))
    assert sorted(everything) == sorted(np.flatnonzero(reachable).tolist())


def test_summary_counts_and_auc():
    def rec(pfc, lifted, failure):
        return dict(candidate=dict(pfc=pfc), lifted=lifted, failure=failure)

    records = [rec(1.0, True, "none"), rec(0.9, True, "none"), rec(0.85, False, "slipped")]
    records += [rec(0.1, False, "not grasped"), rec(0.3, True, "none"), dict(candidate=None)]
    s = summarize(records)
    assert s["candidates"] == 5 and s["lifted"] == 3
    assert s["lift_rate_good"] == pytest.approx(2 / 3) and s["good_candidates"] == 3
    assert s["lift_rate_not_good"] == pytest.approx(0.5)
    # positives 1.0, 0.9, 0.3 vs negatives 0.85, 0.1: 5 of 6 pairs ordered right
    assert s["roc_auc"] == pytest.approx(5 / 6)
    assert [b["candidates"] for b in s["calibration"]] == [1, 1, 0, 3]
    assert s["failures"]["slipped"] == 1 and set(s["failures"]) == set(EXECUTION_FAILURES)
    assert summarize([rec(1.0, True, "none")])["roc_auc"] is None  # one class: undefined
    assert s["expected_label"] is None  # the records have no low-noise estimate


def test_summary_of_the_low_noise_label():
    def rec(pfc, expected, lifted):
        return dict(candidate=dict(pfc=pfc, pfc_expected=expected), lifted=lifted, failure="none")

    # The 16-sample labels misorder one pair; the low-noise ones order every pair right.
    records = [rec(0.9, 0.95, True), rec(0.5, 0.85, True), rec(0.6, 0.2, False)]
    e = summarize(records)["expected_label"]
    assert e["roc_auc"] == pytest.approx(1.0) and summarize(records)["roc_auc"] == 0.5
    assert e["good_candidates"] == 2 and e["lift_rate_good"] == 1.0
    assert e["mean_abs_difference"] == pytest.approx((0.05 + 0.35 + 0.4) / 3)
    assert [b["candidates"] for b in e["calibration"]] == [0, 1, 0, 2]
    assert summarize(records)["enveloping_label"] is None  # no P(FC_env) in these records


def test_contact_agreement_compares_kinematic_and_simulated_links():
    kinematic = [["index3", "thumb2", "palm0", "palm3"], ["index3", "middle3"], []]
    physical = [{"index3": 2.0, "palm": 5.0}, {}, {}]
    c = contact_agreement(kinematic, physical, [True, False, False])
    # {index3, thumb2, palm} vs {index3, palm}: 2/3; {index3, middle3} vs {}: 0; both empty: 1
    assert c["executions"] == 3 and c["mean_jaccard"] == pytest.approx((2 / 3 + 0 + 1) / 3)
    assert c["untouched"] == pytest.approx(2 / 3) and c["mean_jaccard_touching"] == 2 / 3
    assert c["thumb_kinematic"] == pytest.approx(1 / 3) and c["thumb_physical"] == 0.0
    assert c["thumb_agreement"] == pytest.approx(2 / 3)
    assert c["opposed_kinematic"] == pytest.approx(1 / 3)  # a finger against thumb or palm
    assert c["opposed_physical"] == pytest.approx(1 / 3)
    assert c["lift_rate_opposed"] == 1.0 and c["lift_rate_not_opposed"] == 0.0
    assert c["links"]["palm"] == dict(kinematic=1 / 3, physical=1 / 3, both=1 / 3)
    assert c["links"]["middle3"] == dict(kinematic=1 / 3, physical=0.0, both=0.0)
    assert contact_agreement([], [], []) is None
    # records from before the simulated contacts were kept: no comparison
    old_record = dict(candidate=dict(pfc=1.0), lifted=True, failure="none")
    assert summarize([old_record])["contacts"] is None


def test_label_task_validates_its_fields():
    with pytest.raises(ValueError, match="slot"):
        LabelTask(object="multimeter", placement=0, seed=0, slot=3, per_placement=3)
    with pytest.raises(ValueError, match="close"):
        LabelTask(object="multimeter", placement=0, seed=0, slot=0, per_placement=1, close="x")
    with pytest.raises(ValueError, match="near_rigid_threshold"):
        LabelTask(
            object="multimeter",
            placement=0,
            seed=0,
            slot=0,
            per_placement=1,
            near_rigid_threshold=-1.0,
        )
    with pytest.raises(ValueError, match="hand_contact"):
        LabelTask(
            object="multimeter", placement=0, seed=0, slot=0, per_placement=1, hand_contact="x"
        )
    task = LabelTask(
        object="multimeter",
        placement=0,
        seed=0,
        slot=0,
        per_placement=1,
        near_rigid_threshold=0.1,
        hand_contact="hydroelastic",
    )
    assert LabelTask.from_dict(task.to_dict()) == task


def test_bench_label_validity_app(tmp_path):
    out = tmp_path / "lv.json"
    cmd = [sys.executable, str(ROOT / "apps" / "bench_label_validity.py"), "--json", str(out)]
    cmd += ["--objects", "spray_bottle", "--per_placement", "1", "--placements", "1"]
    cmd += ["--workers", "0", "--no_progress"]
    subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=600)
    data = json.loads(out.read_text())
    assert data["config"]["objects"] == ["spray_bottle"] and not data["errors"]
    assert data["all"]["candidates"] == len(data["records"]) == 1
    r = data["records"][0]
    assert 0.0 <= r["candidate"]["pfc"] <= 1.0 and r["failure"] in EXECUTION_FAILURES
    assert 0.0 <= r["candidate"]["pfc_expected"] <= 1.0
    assert data["all"]["expected_label"]["samples"] == 256
    assert 0.0 <= r["candidate"]["pfc_enveloping"] <= 1.0
    assert data["all"]["enveloping_label"]["calibration"]
    assert isinstance(r["contacts"], dict) and data["all"]["contacts"]["executions"] == 1
    bins = data["by_approach"]  # one executed candidate: in the bin of its approach angle
    assert list(bins) == ["0-10", "10-30", "30-60", "60-180"]
    assert sum(b["candidates"] for b in bins.values()) == 1
    lo, hi = next(k for k, b in bins.items() if b["candidates"]).split("-")
    assert float(lo) <= r["candidate"]["from_down_deg"] < float(hi)
    assert out.with_suffix(".png").stat().st_size > 5000
    bad = subprocess.run(
        [*cmd[:4], "--objects", "no_such_thing"], capture_output=True, text=True, timeout=120
    )
    assert bad.returncode == 2 and "--objects" in bad.stderr and "Traceback" not in bad.stderr


def test_motor_force_limit_sets_what_the_hand_can_hold(cylinder_side_grasp):
    """The scenario's hand.max_motor_force reaches both hand motors, and it decides what the
    reference side grasp of the training cylinder holds: at 96 N (the default) it lifts a
    1.2 kg cylinder, the heaviest object the thesis robot lifted (Table 4.6); at 48 N it does
    not."""
    from vhdrake.systems.controllers.tendon_hand_actuator import TendonMotorParams

    assert TendonMotorParams().max_motor_force == 96.0
    lifted = {}
    for force in (48.0, 96.0):
        s = load_scenario(SCENARIO_DIR / "grasp_cylinder.yaml")
        s.object.mass, s.hand.max_motor_force = 1.2, force
        ex = GraspExecution(s)
        hand = ex.station.GetSubsystemByName("hand_actuator")
        assert hand.finger_motor.max_motor_force == hand.thumb_motor.max_motor_force == force
        lifted[force] = ex.run(_world_grasp(ex, cylinder_side_grasp), (0.0, 0.0)).lifted
    assert lifted == {48.0: False, 96.0: True}


class _DivergingSimulator:
    """Wraps a Simulator: after ``at`` s of simulated time, one step makes the plant's state
    non-finite and raises as pydrake does when a system meets it (``blow_up``), or raises a
    Drake error with the state finite."""

    def __init__(self, sim, plant, at: float, blow_up: bool = True):
        self._sim, self._plant, self._at, self._blow_up = sim, plant, at, blow_up

    def __getattr__(self, name):
        return getattr(self._sim, name)

    def AdvanceTo(self, t):
        if t > self._at and not self._blow_up:  # a Drake error with a finite state
            raise RuntimeError("Cannot instantiate plane from normal n_F = [0 0 -4.8e-11]\nmore")
        if t > self._at:
            ctx = self._plant.GetMyMutableContextFromRoot(self._sim.get_mutable_context())
            state = ctx.get_mutable_discrete_state_vector()  # what a blown-up step leaves
            state.SetFromVector(np.full(state.size(), np.nan))
            raise SystemExit("condition 'AllFinite(q)' failed")
        return self._sim.AdvanceTo(t)


def test_a_diverged_or_failed_simulation_is_a_failure_not_a_crash(cylinder_side_grasp):
    ex = GraspExecution(load_scenario(SCENARIO_DIR / "grasp_cylinder.yaml"))
    ex.simulator = _DivergingSimulator(ex.simulator, ex.station.plant(), at=1.0)
    r = ex.run(_world_grasp(ex, cylinder_side_grasp), (0.0, 0.0))
    assert not r.lifted and r.failure == "diverged" and r.failure in EXECUTION_FAILURES
    assert "diverged after t = 0.95 s" in r.outcome and r.sim_time == pytest.approx(0.95)
    ex.simulator = _DivergingSimulator(ex.simulator._sim, ex.station.plant(), 1.0, False)
    r = ex.run(_world_grasp(ex, cylinder_side_grasp), (0.0, 0.0))
    assert not r.lifted and r.failure == "sim error" and r.failure in EXECUTION_FAILURES
    assert r.outcome == (
        "the simulation failed (Cannot instantiate plane from normal n_F = [0 0 -4.8e-11]) "
        "after t = 0.95 s"
    )
