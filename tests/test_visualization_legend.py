"""The colour legend (vhdrake.visualization.legend): one control-panel line per role, in the
colours the drawing functions use (vhdrake.visualization.colors), and every Meshcat app shows
the legend of what it draws. No browser (tests/test_browser.py looks at the pages)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import Rgba

from vhdrake.visualization import colors, draw_legend, start_meshcat
from vhdrake.visualization.colors import LEGEND, hex_color, rating_colors, rgb, variance_colors
from vhdrake.visualization.legend import legend_label, legend_labels, legend_text

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def meshcat():
    return start_meshcat()


def test_draw_legend_adds_one_button_per_role(meshcat):
    meshcat.DeleteAddedControls()
    labels = draw_legend(meshcat, ["visual", "contacts", "grasp_pfc", "contacts"])
    assert labels == legend_labels(["visual", "contacts", "grasp_pfc"])
    assert sorted(meshcat.GetButtonNames()) == sorted(labels)
    assert draw_legend(meshcat, ["visual"]) == labels[:1]  # again: still one line per role
    assert len(meshcat.GetButtonNames()) == 3
    meshcat.DeleteAddedControls()


def test_a_label_shows_the_colour_drawn_and_its_name():
    label = legend_label("contacts")
    assert label.startswith(
        f'<span class="vhdrake-legend" style="color:{hex_color(colors.CONTACT_BLUE)}">■</span> '
    )
    assert label.endswith("blue boxes — contacts with normals (touches)")
    assert legend_text("visual") == "orange — visual points (S1)"
    assert hex_color(colors.VISUAL_ORANGE) == "#ff8c00"
    pfc = legend_label("grasp_pfc")  # two swatches, HTML-escaped text
    assert pfc.count("■") == 2 and "P(FC) &gt; 0.8 / ≤ 0.8" in pfc
    assert re.findall(r"color:(#[0-9a-f]{6})", pfc) == [
        hex_color(colors.GOOD_GREEN),
        hex_color(colors.BAD_RED),
    ]


def test_every_entry_is_well_formed():
    for role, entry in LEGEND.items():
        assert entry.colors and all(isinstance(c, Rgba) for c in entry.colors), role
        assert entry.name and entry.meaning and "<" not in entry.meaning, role
    assert len({legend_text(r) for r in LEGEND}) == len(LEGEND)  # lines tell roles apart


def test_the_colour_maps_run_between_the_legend_swatches():
    low, high = LEGEND["touch_candidates"].colors
    np.testing.assert_allclose(rating_colors(np.array([0.0, 1.0])), [rgb(low), rgb(high)])
    certain, uncertain = LEGEND["variance"].colors
    np.testing.assert_allclose(
        variance_colors(np.array([0.0, 1.0])), [rgb(certain), rgb(uncertain)]
    )


def test_bad_roles_are_refused_naming_the_input(meshcat):
    with pytest.raises(ValueError, match="roles: unknown role 'cloud'"):
        draw_legend(meshcat, ["visual", "cloud"])
    with pytest.raises(ValueError, match="roles: expected a list"):
        draw_legend(meshcat, "visual")


@pytest.mark.parametrize(
    "app",
    ["explore", "explore_station", "gpis_demo", "grasp", "plan_grasps", "view_station"],
)
def test_every_meshcat_app_draws_the_legend(app):
    """Each app that starts Meshcat calls draw_legend (the browser tests check what it shows)."""
    source = (ROOT / "apps" / f"{app}.py").read_text()
    assert "meshcat_from_args(" in source
    assert "draw_legend(meshcat" in source, f"apps/{app}.py starts Meshcat but draws no legend"


def test_no_app_starts_meshcat_without_a_legend():
    for path in sorted((ROOT / "apps").glob("*.py")):
        source = path.read_text()
        if "meshcat_from_args(" in source or "start_meshcat(" in source:
            assert "draw_legend(" in source, f"{path.name} starts Meshcat but draws no legend"
