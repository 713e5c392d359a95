"""The GPIS apps run headless: the demo with --loop_once, the benchmarks in --quick mode."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_gpis_demo_loop_once(run_app):
    stdout = run_app(
        "apps/gpis_demo.py",
        "--loop_once",
        "--object",
        "box",
        "--contacts",
        "12",
        "--resolution",
        "24",
    )
    assert "Meshcat: open http" in stdout
    assert "with_normals: 12 contacts" in stdout and "without_normals: 12 contacts" in stdout


def test_gpis_demo_unknown_object_is_a_clear_error():
    out = subprocess.run(
        [sys.executable, "apps/gpis_demo.py", "--loop_once", "--object", "no_such_thing"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode != 0 and "no_such_thing" in out.stderr


def test_bench_reconstruction_quick(tmp_path, run_app):
    path = tmp_path / "rec.json"
    run_app("apps/bench_reconstruction.py", "--quick", "--json", str(path))
    result = json.loads(path.read_text())
    assert [r["object"] for r in result["rows"]] == ["box", "sphere", "cylinder", "011_banana"]
    banana = result["rows"][3]["noise_free"]
    assert banana["with_normals"]["rmse_mm"] < banana["without_normals"]["rmse_mm"]


def test_bench_gpis_quick_without_peer(tmp_path, run_app):
    path = tmp_path / "gpis.json"
    run_app("apps/bench_gpis.py", "--quick", "--no_gpytorch", "--json", str(path))
    result = json.loads(path.read_text())
    assert [r["N"] for r in result["rows"]] == [100, 250]
    assert all(r["mean_grad_over_exp"] > 0 for r in result["rows"])
    assert set(result["incremental_add"]) == {"100", "500"}
