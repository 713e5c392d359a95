"""The grasp apps run headless: plan_grasps with --loop_once, bench_candidates on one scene."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_plan_grasps_loop_once(run_app):
    stdout = run_app(
        "apps/plan_grasps.py",
        "--loop_once",
        "--object",
        "013_apple",
        "--num_candidates",
        "16",
        "--n_samples",
        "4",
    )
    assert "planner ok: 16 candidates" in stdout
    assert "best candidate #" in stdout and "Meshcat at http" in stdout


def test_plan_grasps_unknown_object_is_a_clear_error():
    out = subprocess.run(
        [sys.executable, "apps/plan_grasps.py", "--loop_once", "--object", "no_such_thing"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2 and "--object" in out.stderr


def test_bench_candidates_one_scene(tmp_path, run_app):
    path = tmp_path / "bench.json"
    stdout = run_app(
        "apps/bench_candidates.py",
        "--json",
        str(path),
        "--quick",
        "--objects",
        "013_apple",
        "--num_candidates",
        "12",
        "--n_samples",
        "4",
        "--workers",
        "0",
    )
    out = json.loads(path.read_text())
    assert out["errors"] == []
    r = out["per_object"]["013_apple"]
    assert r["scenes"] == 1 and r["candidates"] == 12
    assert 0.0 <= r["fraction_truly_good"] <= 1.0 and r["labels_per_s_per_core"] > 0
    assert "| 013_apple | 1 |" in stdout
    assert path.with_suffix(".jsonl").exists()
    # P(FC_env) comes from the same closings: never above P(FC), per candidate
    (record,) = [json.loads(line) for line in path.with_suffix(".jsonl").read_text().splitlines()]
    pfc, env = record["result"]["pfc"], record["result"]["pfc_env"]
    assert len(env) == 12 and all(0.0 <= e <= p <= 1.0 for p, e in zip(pfc, env, strict=True))
    assert r["fraction_truly_good_env"] <= r["fraction_truly_good"]


def _scene(eps, pfc, pfc_env=None):
    s = dict(object="a", epsilon=eps, pfc=pfc, planner=["surface"] * len(eps))
    s.update(num_candidates=len(eps), time_labels_s=1.0, time_plan_s=0.1)
    s.update(time_scene_s=1.0, time_gpis_s=0.1)
    if pfc_env is not None:
        s["pfc_env"] = pfc_env
    return {"result": s}


def test_bench_candidates_summary_against_the_enveloping_label():
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "bench_candidates", ROOT / "apps" / "bench_candidates.py"
    )
    app = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(app)
    # Selected (ε > 0): candidates 0, 1, 2; the top-1 is candidate 1.
    scene = _scene([0.1, 0.3, 0.2, 0.0], [0.9, 0.9, 0.5, 0.9], [0.9, 0.2, 0.1, 0.85])
    r = app.summarise([scene], 0.0)["per_object"]["a"]
    assert r["success_rate"] == 2 / 3 and r["top1_success"] == 1.0
    assert r["success_rate_env"] == 1 / 3 and r["top1_success_env"] == 0.0
    assert r["fraction_truly_good_env"] == 0.5
    old = app.summarise([_scene([0.1], [0.9])], 0.0)  # a record of a run before the variant
    assert old["per_object"]["a"]["success_rate_env"] is None
    assert old["overall"]["fraction_truly_good_env"] is None


def test_bench_candidates_rejects_zero_counts(tmp_path):
    import subprocess
    import sys

    from tests.conftest import ROOT

    for flag in ("--orientations", "--num_candidates"):
        done = subprocess.run(
            [sys.executable, "apps/bench_candidates.py", flag, "0", "--json", str(tmp_path / "x")],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert done.returncode == 2 and f"{flag}: expected an integer ≥ 1" in done.stderr
