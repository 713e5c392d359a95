"""The main app (apps/grasp.py, what `make demo` runs): one headless run of the whole pipeline
writes its verdict and timings and a replayable recording; bad input is refused by name."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_grasp_app_runs_the_pipeline_once(tmp_path, run_app):
    out, rec = tmp_path / "grasp.json", tmp_path / "grasp.html"
    stdout = run_app(
        "apps/grasp.py",
        "--loop_once",
        "--object",
        "cylinder",
        "--touches",
        "0",
        "--max_time",
        "40",
        "--json",
        str(out),
        "--record",
        str(rec),
        "--graphviz",
        str(tmp_path / "grasp.dot"),
    )
    report = json.loads(out.read_text())
    assert report["verdict"] in ("held", "dropped", "failed")
    assert isinstance(report["lifted"], bool) and report["candidates"] == 500
    for mode in ("plan", "rate", "filter"):
        assert mode in report["sim_s"], report["sim_s"]
    # The F/T verdict and the ground truth agree on whether the object came along.
    assert (report["verdict"] == "held") == report["lifted"], report
    assert "Verdict:" in stdout and "time per mode" in stdout and "Meshcat: open http" in stdout
    dot = (tmp_path / "grasp.dot").read_text()
    for system in ("grasp_supervisor", "grasp_trajectory", "grasp_rating", "grasp_planner"):
        assert system in dot
    if not report["lifted"]:
        assert report["failure"] in ("no grasp", "pushed", "slipped", "not grasped", "time out")
    html = rec.read_text()
    assert html.startswith("<!DOCTYPE html>") or "<html" in html[:200]
    assert "animation" in html.lower() and len(html) > 10_000


@pytest.mark.parametrize(
    "args, message",
    [
        (["--rater", "best"], "argument --rater: invalid choice"),
        (["--object", "no_such_object"], "--object"),
        (["--object", "/no/such/mesh.obj"], "mesh file"),
        (["--touches", "-1"], "--touches"),
        (["--max_time", "nan"], "--max_time"),
        (["--record", "out.txt"], "--record: expected a file name ending in .html"),
        (["--json", "/no/such/dir/x.json"], "--json: directory"),
        (["--graphviz", "d.png"], "--graphviz: expected a file name ending in .dot"),
        (["--scenario_text", "object: {nope: 1}"], "scenario text is malformed"),
    ],
)
def test_grasp_app_refuses_bad_input(args, message):
    out = subprocess.run(
        [sys.executable, "apps/grasp.py", "--loop_once", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2, out.stderr[-2000:]
    assert message in out.stderr and "Traceback" not in out.stderr
