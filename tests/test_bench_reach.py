"""bench_reach: the pre-grasp reach benchmark reports both controllers on the same poses."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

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


def test_reach_task_validation_and_resume_refuses_another_config(tmp_path):
    from vhdrake.experiments.runner import task_key
    from vhdrake.experiments.tasks import ReachTask

    t = ReachTask(object="multimeter", pose=0, poses=1, seed=0, settle=2.0)
    assert ReachTask.from_dict(t.to_dict()) == t
    for bad, message in (
        (dict(controller="pid"), "controller: expected one of"),
        (dict(pose=1), "pose: expected < poses"),
        (dict(settle=0.0), "settle: expected a simulated time > 0 s"),
    ):
        with pytest.raises(ValueError, match=message):
            ReachTask(**{**t.to_dict(), **bad})
    line = json.dumps(dict(key=task_key(t), task=t.to_dict(), result=dict(error_m=0.0))) + "\n"
    (tmp_path / "x.jsonl").write_text(line)
    cmd = [sys.executable, str(ROOT / "apps" / "bench_reach.py"), "--objects", "multimeter"]
    cmd += ["--poses", "1", "--settle", "3", "--resume", "--json", str(tmp_path / "x.json")]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "settle: 2.0 there, 3.0 here" in r.stderr
    assert (tmp_path / "x.jsonl").read_text() == line
