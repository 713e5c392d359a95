"""apps/bench_execution.py: the summary on synthetic records, its tasks and placements, bad
input (fast, no simulation) and one real run of the station pipeline on a cylinder."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
from pydrake.math import RigidTransform

from vhdrake.experiments.execution_worker import (
    ExecutionWorker,
    place_oracle,
    resolve_grasp_objects,
    task_scenario,
)
from vhdrake.experiments.tasks import ExecutionTask
from vhdrake.grasping.rating import GroundTruthRater

ROOT = Path(__file__).resolve().parents[1]
APP = ROOT / "apps" / "bench_execution.py"
_spec = importlib.util.spec_from_file_location("bench_execution", APP)
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)


def _run(lifted, verdict, sim=None, wall=None, run_wall=10.0):
    return dict(
        lifted=lifted,
        verdict=verdict,
        sim_s=sim or {"look": 1.0, "grasp": 2.0},
        wall_s=wall or {"look": 3.0},
        sim_time=3.0,
        run_wall_s=run_wall,
    )


def _record(obj, runs, close="coordinated", rater="epsilon", touches=1, attempts=2, mass=0.4):
    first = runs[0]
    within = any(r["lifted"] for r in runs[:2]) if attempts >= 2 else None
    result = dict(
        object=obj,
        mass_kg=mass,
        close=close,
        rater=rater,
        num_touches=touches,
        lifted_within_2=within,
        attempts=runs,
        **first,
    )
    return {"key": f"{obj}{len(runs)}{close}{rater}", "task": {}, "result": result}


def test_summary_on_synthetic_records():
    ref = bench.variant_name("coordinated", "epsilon", 1)
    records = [
        # multimeter: lifted at once; lifted on the 2nd attempt (the F/T said held on a drop
        # in the first); not lifted in 2 attempts.
        _record("multimeter", [_run(True, "held")]),
        _record("multimeter", [_run(False, "held"), _run(True, "held")]),
        _record("multimeter", [_run(False, "dropped"), _run(False, "failed")]),
        # the naive variant on the multimeter: one placement, lifted.
        _record("multimeter", [_run(True, "held")], close="naive"),
        # a primitive, not in Table 4.6: lifted but the F/T says dropped.
        _record("cylinder", [_run(True, "dropped")], mass=0.23),
    ]
    s = bench.summarise([r["result"] for r in records], ref)
    m = s["per_object"]["multimeter"]
    assert m["placements"] == 3
    assert m["lift_first"] == pytest.approx(1 / 3)
    assert m["lift_within_2"] == pytest.approx(2 / 3)
    # 6 runs (all attempts, both variants): 5 agree, the held-on-a-drop one does not.
    assert m["runs"] == 6
    assert m["ft_agreement"] == pytest.approx(5 / 6)
    assert (m["ft_held_not_lifted"], m["ft_lifted_not_held"]) == (1, 0)
    assert m["thesis_table_4_6"] == dict(mass_kg=0.4, lifted=True, attempts=1)
    naive = bench.variant_name("naive", "epsilon", 1)
    assert m["variants"][naive] == dict(placements=1, lift_first=1.0, lift_within_2=1.0)
    assert m["variants"][ref]["lift_first"] == pytest.approx(1 / 3)
    c = s["per_object"]["cylinder"]
    assert c["lift_first"] == 1.0 and c["ft_agreement"] == 0.0 and c["ft_lifted_not_held"] == 1
    assert c["thesis_table_4_6"] is None
    o = s["overall"]
    assert o["objects"] == 2
    assert o["lift_first"] == pytest.approx((1 / 3 + 1) / 2)
    assert o["lift_within_2"] == pytest.approx((2 / 3 + 1) / 2)
    assert o["ft_agreement"] == pytest.approx((5 / 6 + 0) / 2)
    assert o["ft_agreement_pooled"] == pytest.approx(5 / 7)
    assert o["variants"][naive]["objects"] == 1
    assert o["variants"][ref]["lift_first"] == pytest.approx((1 / 3 + 1) / 2)
    # The robot lifted the multimeter at the first attempt.
    assert o["thesis_lift_first"] == 1.0 and o["thesis_lift_within_2"] == 1.0
    t = s["timings"]
    assert t["runs"] == 7
    assert t["per_mode"]["look"] == dict(sim_s=1.0, wall_s=3.0)
    assert t["per_mode"]["grasp"] == dict(sim_s=2.0, wall_s=0.0)  # wall not measured: 0
    assert list(t["per_mode"]) == ["look", "grasp"]  # pipeline order
    assert t["wall_s_per_run"] == 10.0


def test_summary_with_one_attempt_has_no_within_2():
    ref = bench.variant_name("coordinated", "epsilon", 0)
    s = bench.summarise(
        [_record("box", [_run(False, "dropped")], touches=0, attempts=1)["result"]], ref
    )
    assert s["per_object"]["box"]["lift_first"] == 0.0
    assert s["per_object"]["box"]["lift_within_2"] is None
    assert s["overall"]["lift_within_2"] is None and "thesis_lift_first" not in s["overall"]


def test_thesis_table_matches_the_validation_set():
    from vhdrake import objects

    assert set(bench.THESIS_TABLE_4_6) == set(objects.ROBOT_VALIDATION_SET)
    for label, row in bench.THESIS_TABLE_4_6.items():
        assert row["mass_kg"] == objects.ROBOT_VALIDATION_SET[label].mass
    attempts = [r["attempts"] for r in bench.THESIS_TABLE_4_6.values()]
    assert attempts.count(1) == 3 and attempts.count(2) == 5


def test_resolve_grasp_objects():
    labels = resolve_grasp_objects(["validation"])
    assert len(labels) == 8 and labels[0] == "aluminum_profile"
    assert len(resolve_grasp_objects(["test"])) == 12
    assert resolve_grasp_objects(["hammer", "Cylinder", "hammer", "master_chef_can"]) == [
        "hammer",
        "cylinder",
        "002_master_chef_can",
    ]
    with pytest.raises(ValueError, match="unknown object 'spanner'"):
        resolve_grasp_objects(["spanner"])


def test_resolve_grasp_objects_takes_mesh_files_and_sets(tmp_path):
    from vhdrake import objects

    mesh = tmp_path / "tall_box.obj"
    trimesh.creation.box(extents=(0.06, 0.08, 0.2)).export(mesh)
    assert resolve_grasp_objects([str(mesh), "hammer"]) == [str(mesh.resolve()), "hammer"]
    assert resolve_grasp_objects(["primitives"]) == list(objects.PRIMITIVES)
    with pytest.raises(ValueError, match="mesh file not found: 'nowhere/cup.obj'"):
        resolve_grasp_objects(["nowhere/cup.obj"])


def test_execution_task_round_trip_and_checks():
    t = ExecutionTask(object="hammer", placement=2, seed=1, rater="robust", attempts=1)
    assert t.to_dict() == dict(object="hammer", placement=2, seed=1, rater="robust", attempts=1)
    assert ExecutionTask.from_dict(t.to_dict()) == t
    variant = dict(
        min_tilt=10.0,
        priors=True,
        descend_to_contact=0.02,
        robust_pool=5,
        pitch_fallback=True,
        near_rigid_threshold=0.1,
        hand_contact="hydroelastic",
    )
    tilted = ExecutionTask(object="hammer", placement=2, seed=1, **variant)
    assert (
        tilted.to_dict() == dict(object="hammer", placement=2, seed=1, **variant)
        and ExecutionTask.from_dict(tilted.to_dict()) == tilted
    )
    assert tilted.supervisor_params().pitch_scales == (1.0, 0.5, 0.0)
    assert t.supervisor_params().pitch_scales == (1.0,)
    for bad, match in (
        (dict(close="slow"), "close"),
        (dict(rater="best"), "rater"),
        (dict(attempts=0), "attempts"),
        (dict(num_touches=-1), "num_touches"),
        (dict(max_time=0.0), "max_time"),
        (dict(placement=-1), "placement"),
        (dict(min_tilt=90.0), "min_tilt"),
        (dict(priors=1), "priors"),
        (dict(descend_to_contact=-0.01), "descend_to_contact"),
        (dict(robust_pool=0), "robust_pool"),
        (dict(pitch_fallback=1), "pitch_fallback"),
        (dict(near_rigid_threshold=-0.1), "near_rigid_threshold"),
        (dict(near_rigid_threshold=True), "near_rigid_threshold"),
        (dict(near_rigid_threshold=float("nan")), "near_rigid_threshold"),
        (dict(hand_contact="rubber"), "hand_contact"),
    ):
        with pytest.raises(ValueError, match=match):
            ExecutionTask(**{"object": "box", "placement": 0, "seed": 0, **bad})


def test_placements_are_seeded_and_within_3_cm():
    from vhdrake.experiments.execution_worker import placement

    base = (0.65, -0.15)
    ps = [placement(0, k, base) for k in range(50)]
    assert placement(0, 3, base) == ps[3]  # same (seed, index): same placement
    assert placement(1, 3, base) != ps[3]
    xy = np.array([p.xy for p in ps])
    assert np.all(np.abs(xy - base) <= 0.03 + 1e-12)
    assert np.ptp(xy[:, 0]) > 0.03  # spread over the square, not one point
    yaw = np.array([p.yaw_deg for p in ps])
    assert np.all((0 <= yaw) & (yaw < 360)) and np.ptp(yaw) > 180
    assert len({p.run_seed for p in ps}) == 50


@pytest.mark.parametrize(
    "args, message",
    [
        (["--placements", "0"], "--placements: expected an integer ≥ 1"),
        (["--objects", "spanner"], "--objects: unknown object 'spanner'"),
        (["--rater", "best"], "--rater: expected one of epsilon, robust, learned, robust_env"),
        (["--close", "fast"], "--close: expected one of coordinated, naive, both"),
        (["--touches", "-1"], "--touches: expected an integer ≥ 0"),
        (["--max_time", "nan"], "--max_time: expected a positive simulated time"),
        (["--attempts", "3"], "--attempts: expected 1 or 2"),
        (["--descend_to_contact", "-1"], "--descend_to_contact: expected a number in (0, 0.2)"),
        (["--robust_pool", "0"], "--robust_pool: expected an integer ≥ 1"),
    ],
)
def test_bad_input_is_a_clear_error(tmp_path, args, message):
    out = subprocess.run(
        [sys.executable, str(APP), "--json", str(tmp_path / "x.json"), *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2
    assert message in out.stderr and "Traceback" not in out.stderr
    assert not (tmp_path / "x.jsonl").exists()


def test_unwritable_json_is_refused_before_the_run(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    out = subprocess.run(
        [sys.executable, str(APP), "--json", str(blocker / "x.json")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2
    assert "--json: cannot create the folder" in out.stderr and "Traceback" not in out.stderr


def test_one_grasp_of_a_cylinder(tmp_path, run_app):
    """The whole pipeline once (no touch, 40 s simulated, 1 attempt): ~60 s."""
    path = tmp_path / "bench.json"
    stdout = run_app(
        str(APP),
        "--json",
        str(path),
        "--objects",
        "cylinder",
        "--placements",
        "1",
        "--touches",
        "0",
        "--attempts",
        "1",
        "--max_time",
        "40",
        "--workers",
        "0",
        timeout=240,
    )
    assert "| cylinder |" in stdout and "simulated s" in stdout
    out = json.loads(path.read_text())
    assert out["errors"] == []
    (rec,) = out["records"]
    assert isinstance(rec["lifted"], bool)
    assert rec["verdict"] in ("held", "dropped", "failed")
    assert rec["touches"] == 0 and rec["num_touches"] == 0 and rec["num_attempts"] == 1
    assert rec["lifted_within_2"] is None
    assert abs(rec["xy"][0] - 0.62) <= 0.03 and abs(rec["xy"][1] + 0.18) <= 0.03  # grasp.yaml
    assert rec["log"] and all(len(entry) == 3 for entry in rec["log"])
    assert rec["sim_time"] <= 40.0 + 1e-6
    assert sum(rec["sim_s"].values()) == pytest.approx(rec["sim_time"], abs=0.2)
    assert rec["sim_s"]["look"] > 0
    o = out["per_object"]["cylinder"]
    assert o["lift_first"] == float(rec["lifted"])
    assert o["ft_agreement"] == float((rec["verdict"] == "held") == rec["lifted"])


def test_an_oracle_rater_is_placed_on_the_true_mesh_of_each_run():
    """rater "oracle_env": the worker builds a GroundTruthRater and places it on the object's
    mesh at the run's pose; other raters are left alone."""
    worker = ExecutionWorker()
    task = ExecutionTask(object="cylinder", placement=0, seed=0, rater="oracle_env")
    grasping, _ = worker.pipeline(task)
    oracle = grasping.rating.rater
    assert isinstance(oracle, GroundTruthRater) and oracle.label == "pfc_env"
    X_WO = RigidTransform([0.6, -0.2, 0.9])
    assert place_oracle(grasping, X_WO)
    np.testing.assert_allclose(oracle._true.centre[:2], [0.6, -0.2], atol=0.01)  # placed mesh
    eps, _ = worker.pipeline(ExecutionTask(object="cylinder", placement=0, seed=0))
    assert not place_oracle(eps, X_WO)


def test_task_scenario_applies_the_physics_of_the_task():
    s = task_scenario("multimeter", near_rigid_threshold=0.1, hand_contact="hydroelastic")
    assert s.plant_config.sap_near_rigid_threshold == 0.1 and s.hand.contact == "hydroelastic"
    default = task_scenario("multimeter")
    assert default.plant_config.sap_near_rigid_threshold == 1.0 and default.hand.contact == "point"
    with pytest.raises(ValueError, match="hand.contact"):
        task_scenario("multimeter", hand_contact="rubber")
