"""bench_footprint: one task per footprint grasp, checked before the run; resumes only its own
config. (The physics of a run is covered by tests/test_determinism.py.)"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from vhdrake.experiments.runner import task_key
from vhdrake.experiments.tasks import FootprintTask

ROOT = Path(__file__).resolve().parents[1]
APP = ROOT / "apps" / "bench_footprint.py"


def _app(tmp_path, *args):
    cmd = [sys.executable, str(APP), "--json", str(tmp_path / "fp.json"), *args]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)


def test_footprint_task_round_trip_and_validation():
    t = FootprintTask(
        object="061_foam_brick", placement=1, seed=0, reach=0.08, depth=0.01, min_height=0.03,
        preshape="open",
    )  # fmt: skip
    assert FootprintTask.from_dict(t.to_dict()) == t and "close" not in t.to_dict()
    for bad, message in (
        (dict(close="fast"), "close: expected one of"),
        (dict(placement=-1), "placement: expected an integer ≥ 0"),
        (dict(reach=float("nan")), "reach: expected a length ≥ 0 m"),
    ):
        with pytest.raises(ValueError, match=message):
            FootprintTask(**{**t.to_dict(), **bad})


@pytest.mark.parametrize(
    "args, message",
    [
        (["--placements", "0"], "--placements"),
        (["--preshape", "wide"], "--preshape: invalid choice"),
        (["--objects", "spanner"], "--objects: unknown object 'spanner'"),
        (["--workers", "-1"], "--workers"),
    ],
)
def test_bad_input_is_a_clear_error(tmp_path, args, message):
    r = _app(tmp_path, *args)
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "fp.jsonl").exists()


def test_resume_refuses_another_config(tmp_path):
    done = FootprintTask(
        object="061_foam_brick", placement=0, seed=0, reach=0.08, depth=0.01, min_height=0.03,
        preshape="open",
    )  # fmt: skip
    record = dict(key=task_key(done), task=done.to_dict(), result=dict(status="no pose"))
    (tmp_path / "fp.jsonl").write_text(json.dumps(record) + "\n")
    r = _app(tmp_path, "--objects", "061_foam_brick", "--reach", "0.07", "--resume")
    assert r.returncode == 2 and "reach: 0.08 there, 0.07 here" in r.stderr
    assert (tmp_path / "fp.jsonl").read_text() == json.dumps(record) + "\n"  # left as it was
