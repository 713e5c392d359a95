"""bench_reach: the pre-grasp reach benchmark reports both controllers on the same poses."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_bench_reach_reports_both_controllers(tmp_path):
    out = tmp_path / "reach.json"
    cmd = [sys.executable, str(ROOT / "apps" / "bench_reach.py"), "--objects", "multimeter"]
    cmd += ["--poses", "1", "--settle", "2", "--no_progress", "--json", str(out)]
    subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=300)
    data = json.loads(out.read_text())
    assert set(data["controllers"]) == {"handoff", "stall"}
    poses = {c: [r for r in data["runs"] if r["controller"] == c] for c in data["controllers"]}
    assert len(poses["handoff"]) == len(poses["stall"]) == 1
    for r in data["runs"]:
        assert r["object"] == "multimeter" and 0 <= r["error_m"] < 1.0 and r["error_rad"] >= 0
    assert 0.0 <= data["controllers"]["handoff"]["reached"] <= 1.0


def test_bench_reach_refuses_bad_input(tmp_path):
    cmd = [sys.executable, str(ROOT / "apps" / "bench_reach.py"), "--poses", "0"]
    r = subprocess.run(cmd + ["--json", str(tmp_path / "x.json")], capture_output=True, text=True)
    assert r.returncode == 2 and "--poses" in r.stderr and "Traceback" not in r.stderr
