"""bench_grasp_metric: baseline and learned metric rated on the same candidates of one scene."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vhdrake import objects
from vhdrake.experiments.grasp_data import GraspDataWorker
from vhdrake.experiments.grasp_metric_eval import MetricEvalTask, scene_task

ROOT = Path(__file__).resolve().parents[1]
APP = ROOT / "apps" / "bench_grasp_metric.py"


def test_bench_grasp_metric_rates_the_same_candidates(tmp_path):
    out = tmp_path / "m.json"
    name = objects.TEST_SET_YCB[1]
    cmd = [sys.executable, str(APP), "--objects", name, "--orientations", "1"]
    cmd += ["--num_candidates", "30", "--workers", "0", "--no_progress", "--json", str(out)]
    subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=300)
    data = json.loads(out.read_text())
    assert (tmp_path / "m.json.png").stat().st_size > 1000
    assert data["errors"] == [] and data["same_candidates"] is True
    (scene,) = data["scenes"]
    n = scene["num_candidates"]
    assert n > 0 and len(scene["p_g"]) == len(scene["epsilon"]) == len(scene["pfc"]) == n
    assert all(0.0 <= p <= 1.0 for p in scene["p_g"] + scene["pfc"])
    row = data["per_object"][name]
    assert row["scenes"] == 1 and row["candidates"] == n
    for rater, key, thr in (("baseline", "epsilon", 0.0), ("learned", "p_g", 0.95)):
        m = row[rater]
        sel = np.asarray(scene[key]) > thr
        good = np.asarray(scene["pfc"]) > 0.8
        assert m["selected"] == int(sel.sum())
        assert m["fraction_selected"] == pytest.approx(sel.mean())
        if sel.any():
            assert m["precision"] == pytest.approx(good[sel].mean())
            assert m["failure_rate"] == pytest.approx(1 - m["precision"])
        top = scene["pfc"][int(np.argmax(scene[key]))]
        assert m["top1_mean_pfc"] == pytest.approx(top)
        assert m["top1_success"] == float(top > 0.8)
        assert set(data["mean_of_objects"][rater]) >= {"precision", "roc_auc", "top1_success"}


def test_bench_grasp_metric_refuses_bad_input(tmp_path):
    cmd = [sys.executable, str(APP), "--objects", "no_such_object_xyz"]
    r = subprocess.run(cmd + ["--json", str(tmp_path / "x.json")], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    errors = [line for line in r.stderr.splitlines() if "error:" in line]
    assert len(errors) == 1 and "--objects: 'no_such_object_xyz'" in errors[0]


def test_generator_still_refuses_the_evaluation_objects():
    task = scene_task(MetricEvalTask(object=objects.TEST_SET_YCB[0], orientation=0, seed=0))
    with pytest.raises(ValueError, match="never trained"):
        GraspDataWorker().run(dict(task.to_dict(), out="/nonexistent"))
