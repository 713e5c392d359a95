"""The colours of every Meshcat drawing (thesis Table 3.4 for exploration and the GPIS, Fig 4.8
for grasp candidates), the colour maps, and the legend's entries (:data:`LEGEND`, drawn by
:func:`vhdrake.visualization.legend.draw_legend`): one place, so what an app draws and what
its legend says cannot drift apart."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Rgba

# Table 3.4 colour code.
CONTACT_BLUE = Rgba(0.1, 0.3, 0.95, 1.0)  # contacts, fingertip, travelled path
PLAN_BLUE = Rgba(0.1, 0.3, 0.95, 0.4)  # the planned trajectory (translucent)
ESTIMATE_GREY = Rgba(0.6, 0.6, 0.6, 0.85)
OBJECT_YELLOW = Rgba(0.95, 0.8, 0.1, 0.35)  # the ground truth, translucent
LOW_RED = Rgba(0.9, 0.1, 0.1, 1.0)  # low rating, uncertain (end of the colour maps)
HIGH_GREEN = Rgba(0.1, 0.8, 0.2, 1.0)  # high rating, certain
# The visuo-haptic pipeline (ch. 4, Fig 4.8).
VISUAL_ORANGE = Rgba(1.0, 140 / 255, 0.0, 1.0)  # S1: the camera's object points
DEPTH_GREY = Rgba(150 / 255, 150 / 255, 150 / 255, 1.0)  # depth image points near the object
FREE_CYAN = Rgba(0.0, 200 / 255, 220 / 255, 1.0)  # free-space evidence
GOOD_GREEN = Rgba(0.1, 0.75, 0.2, 1.0)  # grasp candidates with P(FC) > PFC_GOOD
BAD_RED = Rgba(0.9, 0.1, 0.1, 1.0)  # the others
CHOSEN_GREEN = Rgba(0.1, 0.8, 0.2, 0.6)  # the chosen grasp's kinematic hand, translucent
HAND_GREY = Rgba(0.35, 0.35, 0.4, 0.9)  # a kinematic hand otherwise
TABLE_BROWN = Rgba(0.55, 0.42, 0.3, 1.0)  # the station's table top (vhdrake.station.build)
PFC_GOOD = 0.8  # P(FC) above which a grasp candidate counts as good (Fig 4.8)


def rgb(rgba: Rgba) -> np.ndarray:
    """The (3,) RGB in [0, 1] of ``rgba``."""
    return np.array([rgba.r(), rgba.g(), rgba.b()])


def rgb255(rgba: Rgba) -> tuple[int, int, int]:
    """The RGB of ``rgba`` as 0–255 integers (the point clouds' colours)."""
    return tuple(int(round(255 * c)) for c in rgb(rgba))


def hex_color(rgba: Rgba) -> str:
    """``#rrggbb`` of ``rgba`` (its alpha dropped), as CSS writes it."""
    return "#{:02x}{:02x}{:02x}".format(*rgb255(rgba))


def variance_colors(variance: np.ndarray, vmax: float | None = None) -> np.ndarray:
    """Map variances to RGB (N, 3): green (certain) → red (uncertain)."""
    v = np.asarray(variance, dtype=np.float64)
    top = vmax if vmax is not None else max(float(np.max(v)) if v.size else 1.0, 1e-12)
    t = np.clip(v / top, 0.0, 1.0)[:, None]
    return (1.0 - t) * rgb(HIGH_GREEN) + t * rgb(LOW_RED)


def rating_colors(ratings: np.ndarray) -> np.ndarray:
    """Map ratings to RGB (N, 3), Table 3.4: red (low) → green (high), scaled to their range."""
    r = np.asarray(ratings, dtype=np.float64).reshape(-1)
    if r.size == 0:
        return np.empty((0, 3))
    lo, hi = float(np.min(r)), float(np.max(r))
    t = (r - lo) / (hi - lo) if hi > lo else np.ones_like(r)
    return (1.0 - t)[:, None] * rgb(LOW_RED) + t[:, None] * rgb(HIGH_GREEN)


# ------------------------------------------------------------------------------------ legend
@dataclass(frozen=True)
class LegendEntry:
    """One role of the legend: its swatches (one colour, or the ends of a colour map, low →
    high, or alternatives), the colour as a user names it, and what it shows."""

    colors: tuple[Rgba, ...]
    name: str
    meaning: str


LEGEND: dict[str, LegendEntry] = {
    "station": LegendEntry(
        (TABLE_BROWN,), "brown", "table; ARMAR-6 and the object in their model colours"
    ),
    "object": LegendEntry((OBJECT_YELLOW,), "yellow, translucent", "ground-truth object"),
    "visual": LegendEntry((VISUAL_ORANGE,), "orange", "visual points (S1)"),
    "depth": LegendEntry((DEPTH_GREY,), "grey dots", "depth image points near the object"),
    "free_space": LegendEntry((FREE_CYAN,), "cyan", "free-space evidence"),
    "contacts": LegendEntry((CONTACT_BLUE,), "blue boxes", "contacts with normals (touches)"),
    "fingertip": LegendEntry((CONTACT_BLUE,), "blue ball", "fingertip"),
    "path": LegendEntry((CONTACT_BLUE,), "blue line", "travelled path"),
    "plan": LegendEntry((PLAN_BLUE,), "pale blue line", "planned trajectory"),
    "estimate": LegendEntry((ESTIMATE_GREY,), "grey", "GPIS estimate (S3)"),
    "variance": LegendEntry(
        (HIGH_GREEN, LOW_RED), "green → red", "GPIS estimate by variance: certain → uncertain"
    ),
    "touch_candidates": LegendEntry(
        (LOW_RED, HIGH_GREEN), "red → green", "touch candidates by rating: low → high"
    ),
    "grasp_ratings": LegendEntry(
        (LOW_RED, HIGH_GREEN), "red → green", "grasp candidates by rating (S5): low → high"
    ),
    "grasp_pfc": LegendEntry(
        (GOOD_GREEN, BAD_RED),
        "green / red",
        f"grasp candidates: P(FC) > {PFC_GOOD:g} / ≤ {PFC_GOOD:g}",
    ),
    "chosen_hand": LegendEntry(
        (CHOSEN_GREEN,), "green, translucent", "chosen grasp (kinematic hand)"
    ),
}
