"""Meshcat drawing of grasp candidates and the kinematic hand (Fig 4.8 colours, from
:mod:`vhdrake.visualization.colors`).

Library code never starts Meshcat: callers pass one. Paths are namespaced by the caller
(e.g. ``/vhdrake/grasps/candidates``). Poses in W, metres.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Box, Capsule, Meshcat, Rgba
from pydrake.math import RigidTransform, RotationMatrix

from vhdrake.grasping.closing import segment_axes
from vhdrake.grasping.hand import HandModel
from vhdrake.visualization.colors import (
    BAD_RED,
    GOOD_GREEN,
    HAND_GREY,
    PFC_GOOD,
    VISUAL_ORANGE,
    rating_colors,
    rgb255,
)
from vhdrake.visualization.drawing import draw_points

CLOUD_ORANGE = rgb255(VISUAL_ORANGE)  # (255, 140, 0): the visual cloud, 0–255


def draw_candidate_arrows(
    meshcat: Meshcat,
    path: str,
    X_WT: np.ndarray,
    pfc: np.ndarray,
    threshold: float = PFC_GOOD,
    length: float = 0.04,
    aim: np.ndarray | None = None,
) -> None:
    """Candidates as arrows ending at their aimed points, green where P(FC) > ``threshold``,
    red otherwise (Fig 4.8). ``X_WT`` (N, 4, 4) TCP poses; ``aim`` (N, 3) arrow tips
    (default: the TCP positions)."""
    X = np.asarray(X_WT, dtype=float).reshape(-1, 4, 4)
    p = np.asarray(pfc, dtype=float).reshape(-1)
    if len(p) != len(X):
        raise ValueError(f"pfc: expected {len(X)} values (one per candidate), got {len(p)}")
    meshcat.Delete(path)
    tip = X[:, :3, 3] if aim is None else np.asarray(aim, dtype=float).reshape(-1, 3)
    a = X[:, :3, 2]
    tail = tip - length * a
    # Arrow heads: two short strokes back from the tip, in the TCP x–z plane.
    head = 0.25 * length
    x = X[:, :3, 0]
    for name, mask, rgba in (("good", p > threshold, GOOD_GREEN), ("bad", p <= threshold, BAD_RED)):
        if not np.any(mask):
            continue
        starts = np.vstack([tail[mask], tip[mask], tip[mask]])
        ends = np.vstack(
            [
                tip[mask],
                tip[mask] - head * (a[mask] + 0.5 * x[mask]),
                tip[mask] - head * (a[mask] - 0.5 * x[mask]),
            ]
        )
        meshcat.SetLineSegments(f"{path}/{name}", starts.T, ends.T, 2.0, rgba)


def draw_rated_candidates(
    meshcat: Meshcat, path: str, X_WT: np.ndarray, scores: np.ndarray, length: float = 0.04
) -> None:
    """Candidates as short segments along their approach ending at their TCP, coloured by
    their rating (Table 3.4: red low → green high, in 5 bins over the scores' range)."""
    X = np.asarray(X_WT, dtype=float).reshape(-1, 4, 4)
    r = np.asarray(scores, dtype=float).reshape(-1)
    if len(r) != len(X):
        raise ValueError(f"scores: expected {len(X)} values (one per candidate), got {len(r)}")
    meshcat.Delete(path)
    if not len(r):
        return
    tip = X[:, :3, 3]
    tail = tip - length * X[:, :3, 2]
    colors = rating_colors(r)
    lo, hi = float(r.min()), float(r.max())
    bins = (
        np.minimum((4.999 * (r - lo) / (hi - lo)).astype(int), 4) if hi > lo else np.full(len(r), 4)
    )
    for b in np.unique(bins):
        m = bins == b
        rgb = colors[m].mean(axis=0)
        meshcat.SetLineSegments(f"{path}/bin{b}", tail[m].T, tip[m].T, 2.0, Rgba(*rgb, 1.0))


def draw_hand(
    meshcat: Meshcat,
    path: str,
    hand: HandModel,
    X_WT: np.ndarray,
    theta: np.ndarray,
    rgba: Rgba = HAND_GREY,
) -> None:
    """The kinematic hand (palm box and segment capsules) with its TCP at ``X_WT`` (4, 4) and
    joint angles ``theta`` (14,) rad."""
    X_WP = np.asarray(X_WT, dtype=float) @ np.linalg.inv(hand.X_PT)
    T_WP = RigidTransform(X_WP)
    meshcat.SetObject(f"{path}/palm", Box(*(2 * hand.palm_half)), rgba)
    meshcat.SetTransform(f"{path}/palm", T_WP @ RigidTransform(hand.palm_center))
    theta = np.asarray(theta, dtype=float).reshape(-1)
    k = 0
    to_x = RotationMatrix.MakeYRotation(np.pi / 2)  # capsule axis z → link x
    for d in hand.digits:
        F = hand.digit_frames(d, theta[k : k + d.n_joints])
        for j, (start, axis) in enumerate(zip(*segment_axes(d), strict=True)):
            name = f"{path}/{d.name}{j + 1}"
            meshcat.SetObject(name, Capsule(d.radius, max(axis, 1e-6)), rgba)
            X_PL = RigidTransform(F[j])
            mid = [start + axis / 2, 0.0, 0.0]
            meshcat.SetTransform(name, T_WP @ X_PL @ RigidTransform(to_x, mid))
        k += d.n_joints


def draw_cloud(
    meshcat: Meshcat, path: str, points: np.ndarray, rgb=CLOUD_ORANGE, size: float = 0.005
) -> None:
    """A point cloud (N, 3) in W as coloured squares (``rgb`` as 0–255 integers)."""
    draw_points(meshcat, path, points, np.asarray(rgb, dtype=np.float64) / 255.0, size)
