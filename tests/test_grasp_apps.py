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
