"""Validation metrics of the grasp metric: soft BCE, precision/recall at selection thresholds
and as a curve, ROC AUC. A grasp is a *success* when its ground-truth P(FC) label exceeds
``success`` (0.8, issue 12 §5); the metric *selects* it when its predicted probability exceeds
a threshold."""

from __future__ import annotations

import numpy as np

SUCCESS_PFC = 0.8  # ground-truth P(FC) above which a grasp counts as a success
THRESHOLDS = (0.95, 0.5)  # selection thresholds on the predicted probability


def soft_bce(prob, label, eps: float = 1e-7) -> float:
    """Mean binary cross-entropy of probabilities ``prob`` against soft labels in [0, 1]."""
    p = np.clip(np.asarray(prob, np.float64), eps, 1 - eps)
    y = np.asarray(label, np.float64)
    return float(-np.mean(y * np.log(p) + (1 - y) * np.log(1 - p)))


def roc_auc(score, positive) -> float:
    """Area under the ROC curve (Mann–Whitney U with mid-ranks for ties); NaN when one class
    is missing."""
    s = np.asarray(score, np.float64).reshape(-1)
    pos = np.asarray(positive, bool).reshape(-1)
    n_pos, n_neg = int(pos.sum()), int((~pos).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    order = np.argsort(s, kind="mergesort")
    ranks = np.empty(len(s))
    sorted_s = s[order]
    # mid-ranks of tied groups (1-based)
    starts = np.r_[0, np.flatnonzero(np.diff(sorted_s)) + 1]
    ends = np.r_[starts[1:], len(s)]
    for a, b in zip(starts, ends, strict=True):
        ranks[order[a:b]] = 0.5 * (a + b - 1) + 1
    u = ranks[pos].sum() - n_pos * (n_pos + 1) / 2
    return float(u / (n_pos * n_neg))


def precision_recall_curve(score, positive) -> dict:
    """Precision and recall of selecting ``score ≥ t`` for every distinct score ``t`` (highest
    first; tied scores are selected together), and the average precision (the step integral
    of precision over recall). Empty arrays and NaN AP when there is no positive."""
    s = np.asarray(score, np.float64).reshape(-1)
    pos = np.asarray(positive, bool).reshape(-1)
    if len(s) != len(pos):
        raise ValueError(f"score and positive differ in length: {len(s)} != {len(pos)}")
    if not pos.any():
        return dict(threshold=np.zeros(0), precision=np.zeros(0), recall=np.zeros(0), ap=np.nan)
    order = np.argsort(-s, kind="mergesort")
    s, pos = s[order], pos[order]
    last = np.r_[np.flatnonzero(np.diff(s)), len(s) - 1]  # last index of each tied group
    tp = np.cumsum(pos)[last]
    precision, recall = tp / (last + 1), tp / pos.sum()
    ap = float(np.sum(np.diff(np.r_[0.0, recall]) * precision))
    return dict(threshold=s[last], precision=precision, recall=recall, ap=ap)


def selection_metrics(prob, label, threshold: float, success: float = SUCCESS_PFC) -> dict:
    """Precision (NaN when nothing is selected), recall, number and fraction selected."""
    p = np.asarray(prob, np.float64)
    good = np.asarray(label, np.float64) > success
    sel = p > threshold
    tp = int((sel & good).sum())
    return dict(
        precision=tp / int(sel.sum()) if sel.any() else float("nan"),
        recall=tp / int(good.sum()) if good.any() else float("nan"),
        selected=int(sel.sum()),
        selected_fraction=float(sel.mean()) if len(p) else 0.0,
    )


def validation_metrics(prob, label, thresholds=THRESHOLDS, success: float = SUCCESS_PFC) -> dict:
    """BCE, ROC AUC, the success base rate and per-threshold selection metrics
    (``"at_0.95"`` …)."""
    label = np.asarray(label, np.float64)
    out = dict(
        samples=int(len(label)),
        bce=soft_bce(prob, label),
        auc=roc_auc(prob, label > success),
        success_rate=float((label > success).mean()) if len(label) else float("nan"),
        mean_prob=float(np.mean(prob)) if len(label) else float("nan"),
    )
    for t in thresholds:
        out[f"at_{t:g}"] = selection_metrics(prob, label, t, success)
    return out


def per_scene_top1(scores: dict, label, scene, success: float = SUCCESS_PFC) -> dict:
    """For each rater in ``scores`` (name → (N,) scores, higher better) over the candidates of
    several scenes (``scene`` (N,) ids): the mean over scenes of the top-rated candidate's
    label, and the fraction of scenes whose top candidate is a success; plus the oracle."""
    label = np.asarray(label, np.float64)
    scene = np.asarray(scene)
    ids = np.unique(scene)
    out: dict = dict(scenes=int(len(ids)))
    for name, s in dict(scores, oracle=label).items():
        s = np.asarray(s, np.float64)
        top = np.array([label[scene == k][np.argmax(s[scene == k])] for k in ids])
        out[name] = dict(
            top1_mean_pfc=float(top.mean()) if len(top) else float("nan"),
            top1_success=float((top > success).mean()) if len(top) else float("nan"),
        )
    return out
