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
    assert (tmp_path / "m.json.pr.png").stat().st_size > 1000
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
        curve = data["pr_curves"][rater]
        if good.any():
            assert curve["recall"][-1] == 1.0 and len(curve["recall"]) <= 300
            assert curve["average_precision"] == pytest.approx(m["average_precision"])
            rule = curve["rule"]["precision"]
            assert rule == (pytest.approx(m["precision"]) if sel.any() else None)
    # --resume finds the scene done: the same figures without running it again
    subprocess.run(cmd + ["--resume"], check=True, capture_output=True, text=True, timeout=300)
    again = json.loads(out.read_text())
    assert again["per_object"] == data["per_object"]
    assert len(out.with_suffix(".jsonl").read_text().splitlines()) == 1  # not run twice


def test_bench_grasp_metric_refuses_bad_input(tmp_path):
    cmd = [sys.executable, str(APP), "--objects", "no_such_object_xyz"]
    r = subprocess.run(cmd + ["--json", str(tmp_path / "x.json")], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    errors = [line for line in r.stderr.splitlines() if "error:" in line]
    assert len(errors) == 1 and "--objects: unknown object 'no_such_object_xyz'" in errors[0]


def test_generator_still_refuses_the_evaluation_objects():
    task = scene_task(MetricEvalTask(object=objects.TEST_SET_YCB[0], orientation=0, seed=0))
    with pytest.raises(ValueError, match="never trained"):
        GraspDataWorker().run(dict(task.to_dict(), out="/nonexistent"))


def test_touch_sweep_scenes_share_the_orientation_and_fix_the_touch_count():
    base = dict(object=objects.TEST_SET_YCB[0], orientation=2, seed=0)
    drawn = scene_task(MetricEvalTask(**base))
    swept = [scene_task(MetricEvalTask(**base, touches=k)) for k in range(4)]
    assert [s.n_touches for s in swept] == [0, 1, 2, 3]
    assert {s.yaw for s in swept} == {drawn.yaw}
    assert {s.index for s in swept} == {drawn.index}
    assert "touches" not in MetricEvalTask(**base).to_dict()  # old records keep their keys
    with pytest.raises(ValueError, match="touches"):
        MetricEvalTask(**base, touches=-1)


def _bench_module():
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_grasp_metric", APP)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_touch_table_is_the_top1_per_touch_count_mean_of_objects(tmp_path):
    bench = _bench_module()

    def scene(obj, k, pfc, eps, p_g):
        return dict(
            object=obj,
            n_touches=k,
            num_touches=k,
            num_candidates=len(pfc),
            pfc=pfc,
            epsilon=eps,
            p_g=p_g,
        )

    results = [
        scene("a", 0, [0.9, 0.1], [0.2, 0.5], [0.99, 0.1]),  # ε picks 0.1, learned 0.9
        scene("b", 0, [0.9, 0.1], [0.5, 0.2], [0.1, 0.99]),  # ε picks 0.9, learned 0.1
        scene("a", 1, [0.9, 0.1], [0.5, 0.2], [0.99, 0.1]),
        scene("b", 1, [0.5, 0.95], [0.0, 0.1], [0.2, 0.97]),
    ]
    rows = bench.touch_table(results, ["a", "b"], max_touches=2)
    assert [r["touches"] for r in rows] == [0, 1, 2] and [r["scenes"] for r in rows] == [2, 2, 0]
    assert rows[0]["baseline"]["top1_success"] == pytest.approx(0.5)
    assert rows[0]["learned"]["top1_mean_pfc"] == pytest.approx(0.5)
    assert rows[1]["baseline"]["top1_success"] == pytest.approx(1.0)
    assert rows[1]["learned"]["top1_mean_pfc"] == pytest.approx((0.9 + 0.95) / 2)
    assert rows[2]["baseline"]["top1_success"] is None and rows[2]["touches_made"] is None
    bench.plot_touch_table(rows, tmp_path / "t.png")  # a count without scenes is left out
    assert (tmp_path / "t.png").stat().st_size > 1000
