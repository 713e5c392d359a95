"""Training of the grasp metric: exact resume, checkpoints, metrics, the training app."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from test_learning_dataset import make_synthetic_dataset

from vhdrake.experiments import grasp_data_store as store
from vhdrake.learning.dataset import GraspDataset
from vhdrake.learning.features import FeatureParams
from vhdrake.learning.metrics import (
    per_scene_top1,
    precision_recall_curve,
    roc_auc,
    selection_metrics,
    soft_bce,
    validation_metrics,
)
from vhdrake.learning.network import NetworkConfig
from vhdrake.learning.training import CHECKPOINT, WEIGHTS, TrainConfig, load_weights, train

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = make_synthetic_dataset(tmp_path_factory.mktemp("train_data"), n_scenes=4, n_cand=40)
    ds = GraspDataset.load(root, reader=store.read_scene, params=FeatureParams(size=16))
    return root, ds, ds.split(0.25, seed=0)


def _config(**kw):
    base = dict(epochs=3, batch_size=16, seed=5, threads=1, val_every=4, val_subset=16)
    return TrainConfig(**(base | kw))


def test_resume_continues_exactly(data, tmp_path):
    _, ds, split = data
    steps_per_epoch = -(-len(split.train) // 16)
    n = steps_per_epoch + 3  # the halves meet mid-epoch, the run crosses an epoch end
    straight, _ = train(ds, split, tmp_path / "a", _config(max_steps=n), progress=False)
    train(ds, split, tmp_path / "b", _config(max_steps=n // 2), progress=False)
    ck = torch.load(tmp_path / "b" / CHECKPOINT, weights_only=True)
    assert ck["step"] == n // 2 and ck["epoch"] == 0 and ck["batch"] == n // 2
    resumed, summary = train(
        ds, split, tmp_path / "b", _config(max_steps=n), resume=True, progress=False
    )
    assert summary["steps"] == n and summary["epochs_completed"] == 1
    a, b = straight.state_dict(), resumed.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    # and a run without the resume's restored state differs (the test can fail)
    other, _ = train(ds, split, tmp_path / "c", _config(max_steps=n, seed=6), progress=False)
    assert not all(torch.equal(a[k], other.state_dict()[k]) for k in a)
    # the shipped-weights file of the run holds the same weights and reloads
    model, features, info = load_weights(tmp_path / "b" / WEIGHTS)
    assert features == ds.params and info["step"] == n
    assert all(torch.equal(b[k].float(), model.state_dict()[k]) for k in b)
    with pytest.raises(ValueError, match="batch_size"):
        train(ds, split, tmp_path / "b", _config(batch_size=8), resume=True, progress=False)


def test_an_early_stop_validates_the_subset_or_everything(data, tmp_path):
    _, ds, split = data
    for stop_val, rows in (("subset", 16), ("full", len(split.val))):
        config = _config(max_steps=3, val_every=0, stop_val=stop_val)
        _, summary = train(ds, split, tmp_path / stop_val, config, progress=False)
        last = summary["history"]["val"][-1]
        assert summary["stopped"] == "max_steps" and last["step"] == 3
        assert last["full"] == (stop_val == "full") and last["samples"] == rows, last
    with pytest.raises(ValueError, match="stop_val"):
        TrainConfig(stop_val="never")


def test_prefetched_features_train_the_same_weights(data, tmp_path):
    _, ds, split = data
    n = -(-len(split.train) // 16) + 2  # across an epoch end, where the next order begins
    a, _ = train(ds, split, tmp_path / "a", _config(max_steps=n, prefetch=True), progress=False)
    b, _ = train(ds, split, tmp_path / "b", _config(max_steps=n, prefetch=False), progress=False)
    sa, sb = a.state_dict(), b.state_dict()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)


def test_training_lowers_the_loss_and_reports_validation_metrics(data, tmp_path):
    _, ds, split = data
    _, s = train(ds, split, tmp_path, _config(epochs=4, bf16=False, lr=1e-3), progress=False)
    assert s["stopped"] == "done" and s["epochs_completed"] == 4
    full = [h for h in s["history"]["val"] if h["full"]]
    assert len(full) == 4 and full[-1]["bce"] < full[0]["bce"]
    assert {"bce", "auc", "at_0.95", "at_0.5", "top1", "epsilon_auc"} <= set(s["val"])
    assert s["val"]["top1"]["scenes"] == len(set(ds.scene[split.val]))
    assert s["samples_per_s"] > 0 and (tmp_path / CHECKPOINT).is_file()


def test_a_p_fc_env_head_learns_its_label_and_reports_its_metrics(data, tmp_path):
    """outputs=("pfc", "pfc_env"): the loss is the mean BCE of both heads, the validation
    reports the second head's metrics with the prefix "pfc_env_"; resuming a checkpoint whose
    network config predates the outputs field reads it as the single P(FC) head."""
    _, ds, split = data
    net = NetworkConfig(grid_size=16, outputs=("pfc", "pfc_env"))
    cfg = _config(epochs=4, bf16=False, lr=1e-3)
    model, s = train(ds, split, tmp_path / "two", cfg, network=net, progress=False)
    full = [h for h in s["history"]["val"] if h["full"]]
    assert full[-1]["pfc_env_bce"] < full[0]["pfc_env_bce"] and full[-1]["bce"] < full[0]["bce"]
    assert {"pfc_env_auc", "pfc_env_at_0.95", "top1"} <= set(s["val"])
    assert s["network"]["outputs"] == ("pfc", "pfc_env") and model.head.out_features == 2
    one = tmp_path / "one"
    train(ds, split, one, _config(max_steps=2), progress=False)
    ck = torch.load(one / CHECKPOINT, weights_only=True)
    del ck["meta"]["network"]["outputs"]
    torch.save(ck, one / CHECKPOINT)
    _, s = train(ds, split, one, _config(max_steps=4), resume=True, progress=False)
    assert s["steps"] == 4
    with pytest.raises(ValueError, match="network"):
        train(ds, split, one, _config(max_steps=6), network=net, resume=True, progress=False)


def test_metrics():
    rng = np.random.default_rng(1)
    score, pos = rng.random(200), rng.random(200) < 0.3
    brute = np.mean([(a > b) + 0.5 * (a == b) for a in score[pos] for b in score[~pos]])
    assert roc_auc(score, pos) == pytest.approx(brute)
    assert roc_auc(np.r_[0.1, 0.1, 0.9], [False, True, True]) == pytest.approx(0.75)  # ties
    assert np.isnan(roc_auc(score, np.zeros(200, bool)))
    m = selection_metrics([0.99, 0.97, 0.6, 0.2], [0.9, 0.5, 0.85, 1.0], 0.95)
    assert m["precision"] == 0.5 and m["recall"] == pytest.approx(1 / 3) and m["selected"] == 2
    assert soft_bce([0.5], [0.5]) == pytest.approx(np.log(2))
    top = per_scene_top1(
        dict(good=[0.9, 0.1, 0.2, 0.8], bad=[0.1, 0.9, 0.8, 0.2]),
        [1.0, 0.0, 0.5, 0.9],
        [0, 0, 1, 1],
    )
    assert top["good"] == dict(top1_mean_pfc=0.95, top1_success=1.0)
    assert top["bad"]["top1_success"] == 0.0 and top["oracle"]["top1_mean_pfc"] == 0.95
    v = validation_metrics(np.array([0.99, 0.1]), np.array([0.9, 0.1]))
    assert v["auc"] == 1.0 and v["at_0.95"]["precision"] == 1.0 and v["success_rate"] == 0.5


def test_precision_recall_curve_selects_tied_scores_together():
    rng = np.random.default_rng(2)
    score, pos = rng.integers(0, 20, 300) / 20, rng.random(300) < 0.3
    c = precision_recall_curve(score, pos)
    assert np.array_equal(c["threshold"], np.unique(score)[::-1])
    for t, p, r in zip(c["threshold"], c["precision"], c["recall"], strict=True):
        assert p == pytest.approx(pos[score >= t].mean())
        assert r == pytest.approx(pos[score >= t].sum() / pos.sum())
    assert c["recall"][-1] == 1.0 and c["precision"][-1] == pytest.approx(pos.mean())
    perfect = precision_recall_curve([0.9, 0.8, 0.1], [True, True, False])
    assert perfect["ap"] == 1.0 and perfect["precision"].tolist() == [1.0, 1.0, 2 / 3]
    # the step integral: recall 1/2 at precision 1, the tie adds recall 1/2 at precision 2/3
    tied = precision_recall_curve([0.9, 0.5, 0.5, 0.1], [1, 0, 1, 0])
    assert tied["ap"] == pytest.approx(0.5 + 0.5 * 2 / 3)
    assert np.isnan(precision_recall_curve(score, np.zeros(300, bool))["ap"])
    with pytest.raises(ValueError, match="length"):
        precision_recall_curve([0.1, 0.2], [True])


def test_training_app_writes_weights_curves_and_summary(data, tmp_path):
    root, _, _ = data
    out = tmp_path / "run"
    cmd = [
        sys.executable, str(ROOT / "apps" / "train_grasp_metric.py"), "--data", str(root),
        "--out", str(out), "--max_steps", "3", "--val_every", "2", "--val_fraction", "0.25",
        "--validate_features", "8", "--no_progress", "--json", str(tmp_path / "s.json"),
        "--outputs", "pfc", "pfc_env",
    ]  # fmt: skip
    run = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-3000:]
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["steps"] == 3 and summary["dataset"]["scenes"] == 4
    assert summary["split"]["val_objects"] and summary["feature_validation"]["grasps"] == 8
    assert (out / "training_curves.png").stat().st_size > 1000 and (out / WEIGHTS).is_file()
    assert summary["network"]["outputs"] == ["pfc", "pfc_env"] and "pfc_env_auc" in summary["val"]
    bad = subprocess.run([*cmd[:-3], "--outputs", "pfc_env"], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)  # fmt: skip
    assert bad.returncode == 2 and "--outputs" in bad.stderr and "Traceback" not in bad.stderr


def test_bf16_by_default_only_where_the_cpu_has_it(monkeypatch):
    from vhdrake.learning import rater as rater_module
    from vhdrake.learning import training
    from vhdrake.learning.network import build_network

    for native in (False, True):
        monkeypatch.setattr(training, "native_bf16", lambda native=native: native)
        monkeypatch.setattr(rater_module, "native_bf16", lambda native=native: native)
        assert TrainConfig().bf16 is native
        assert rater_module.LearnedRater(build_network(), FeatureParams()).bf16 is native
    assert TrainConfig(bf16=True).bf16 is True and TrainConfig(bf16=False).bf16 is False
