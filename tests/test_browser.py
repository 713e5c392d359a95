"""What a user sees: every Meshcat app's page, loaded by headless Chromium (Debian's
``chromium``, WebGL through SwiftShader), shows the app's objects, the scene tree holds the
paths the app draws, and the control panel holds the colour legend of what it draws (each line
in the colour of :data:`vhdrake.visualization.colors.LEGEND`); a ``--record`` file replays in
the browser without Python.

Marked ``browser``: ``make browser-test`` installs Chromium when missing and runs them;
``make test`` runs them when Chromium is present and skips them, saying why, when it is not.
Screenshots are kept under pytest's tmp dir (``--basetemp``) and, when
``VHDRAKE_BROWSER_SHOTS`` names a folder, copied there as ``<app>.png``.
"""

from __future__ import annotations

import base64
import html
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_meshcat_binding import MESHCAT_APPS, ROOT, ServedApp

from vhdrake.visualization.colors import LEGEND, hex_color
from vhdrake.visualization.legend import LEGEND_CLASS, legend_text
from vhdrake.visualization.screenshot import (
    CHROMIUM,
    MIN_FOREGROUND,
    WINDOW,
    dump_dom,
    foreground_fraction,
    is_meshcat_sky,
    shows_a_scene,
)
from vhdrake.visualization.screenshot import screenshot as _screenshot

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(
        CHROMIUM is None,
        reason="headless Chromium not found: `make browser-test` installs Debian's chromium",
    ),
]


# The legend each app's run of MESHCAT_APPS shows (roles of colors.LEGEND, in order).
APP_LEGENDS = {
    "gpis_demo": ["object", "variance", "contacts"],
    "explore": ["object", "estimate", "contacts", "fingertip", "path", "plan", "touch_candidates"],
    "explore_station": ["station", "depth", "visual", "contacts", "estimate"],
    "plan_grasps": ["object", "estimate", "visual", "contacts", "grasp_pfc", "chosen_hand"],
    "view_station": ["station"],
}
_LEGEND_LINE = re.compile(
    r'<span class="property-name"[^>]*>((?:<span class="'
    + LEGEND_CLASS
    + r'" style="color:\s*[^"]*">■</span>)+)\s*([^<]*)</span>'
)


def legend_in_page(dom: str) -> list[tuple[list[str], str]]:
    """The legend lines of a Meshcat page's DOM, in order: (swatch colours as CSS gives
    them, the text)."""
    return [
        (re.findall(r"color:\s*([^\";]+)", swatches), html.unescape(text).strip())
        for swatches, text in _LEGEND_LINE.findall(dom)
    ]


def assert_shows_legend(dom: str, roles: list[str], what: str) -> None:
    found = legend_in_page(dom)
    expected = [([hex_color(c) for c in LEGEND[r].colors], legend_text(r)) for r in roles]
    assert found == expected, f"{what}: legend {found}, expected {expected}"


def screenshot(url: str, path: Path) -> np.ndarray:
    """Headless Chromium's screenshot of ``url`` saved to ``path``; (H, W, 3) floats in [0, 1]."""
    image = _screenshot(url, path)
    assert image.shape[:2] == (WINDOW[1], WINDOW[0]), image.shape
    return image


def keep(path: Path, name: str) -> None:
    """Copy a screenshot to ``$VHDRAKE_BROWSER_SHOTS/<name>.png`` when that is set."""
    folder = os.environ.get("VHDRAKE_BROWSER_SHOTS")
    if folder:
        Path(folder).mkdir(parents=True, exist_ok=True)
        shutil.copy(path, Path(folder) / f"{name}.png")


def assert_shows_a_scene(image: np.ndarray, what: str) -> None:
    why_not = shows_a_scene(image)
    assert why_not is None, f"{what}: {why_not}"


def recorded_paths(html: str) -> set[str]:
    """Scene-tree paths set in a Meshcat static HTML (its base64 msgpack commands)."""
    msgpack = pytest.importorskip("msgpack")
    paths = set()
    for blob in re.findall(r'data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"', html):
        command = msgpack.unpackb(base64.b64decode(blob), raw=False, strict_map_key=False)
        if isinstance(command, dict) and isinstance(command.get("path"), str):
            paths.add(command["path"])
    return paths


def assert_has_paths(paths: set[str], expected: list[str], what: str) -> None:
    for path in expected:
        assert any(
            p == q or p.startswith(q + "/") for p in paths for q in (path, "/drake" + path)
        ), f"{what}: no {path} in the scene tree; has {sorted(paths)[:30]}"


def test_an_empty_or_missing_page_fails_the_checks(tmp_path):
    """The checks can fail: Meshcat with only its grid is blank, and a page that is not
    there (a browser's error page) is not Meshcat's."""
    from vhdrake.visualization import start_meshcat

    meshcat = start_meshcat()
    for i, camera in enumerate((None, ([0.5, -0.4, 0.4], [0.0, 0.0, 0.05]))):
        if camera is not None:
            meshcat.SetCameraPose(*camera)
        image = screenshot(meshcat.web_url(), tmp_path / f"grid_only_{i}.png")
        assert is_meshcat_sky(image)
        assert foreground_fraction(image) < MIN_FOREGROUND
    error_page = "data:text/html,<h1>This site can't be reached</h1>"
    assert not is_meshcat_sky(screenshot(error_page, tmp_path / "error_page.png"))


@pytest.mark.timeout(120)
@pytest.mark.parametrize("app", sorted(MESHCAT_APPS))
def test_app_page_shows_its_scene(app, tmp_path):
    args, expected = MESHCAT_APPS[app]
    record = tmp_path / f"{app}.html"
    with ServedApp(args, hold=60.0, extra=("--record", str(record))) as served:
        url = served.wait_until_serving()
        shot = tmp_path / f"{app}.png"
        image = screenshot(url, shot)
        keep(shot, app)
        for _ in range(3):  # a loaded machine may dump the page before the panel arrives
            dom = dump_dom(url, tmp_path / f"{app}.profile")
            if legend_in_page(dom):
                break
    assert_shows_a_scene(image, app)
    assert_has_paths(recorded_paths(record.read_text()), expected, app)
    assert_shows_legend(dom, APP_LEGENDS[app], app)


def test_the_legend_check_can_fail(tmp_path):
    """A page whose legend lacks a role, or shows it in another colour, fails the check."""
    from vhdrake.visualization import draw_legend, start_meshcat

    meshcat = start_meshcat()
    labels = draw_legend(meshcat, ["visual", "contacts"])
    meshcat.AddButton(labels[1].replace(hex_color(LEGEND["contacts"].colors[0]), "#ff0000"))
    meshcat.DeleteButton(labels[1])
    dom = dump_dom(meshcat.web_url(), tmp_path / "dom.profile")
    assert legend_in_page(dom)[0] == (["#ff8c00"], legend_text("visual"))
    with pytest.raises(AssertionError, match="legend"):
        assert_shows_legend(dom, ["visual", "contacts"], "a wrong colour")
    with pytest.raises(AssertionError, match="legend"):
        assert_shows_legend(dom, ["visual"], "a line too many")


@pytest.mark.timeout(120)
def test_a_recording_replays_in_the_browser(tmp_path):
    """``--record`` writes one HTML file that shows the scene with no server running."""
    args, expected = MESHCAT_APPS["plan_grasps"]
    record = tmp_path / "plan_grasps.html"
    done = subprocess.run(
        [sys.executable, *args, "--loop_once", "--record", str(record)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=90,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert not list(tmp_path.glob(".plan_grasps.html.*")), "a temporary file was left behind"
    shot = tmp_path / "recording.png"
    image = screenshot(record.as_uri(), shot)
    keep(shot, "plan_grasps_recording")
    assert_shows_a_scene(image, "the recording")
    assert_has_paths(recorded_paths(record.read_text()), expected, "the recording")


@pytest.mark.timeout(150)
def test_grasp_app_recording_shows_the_station(tmp_path):
    """apps/grasp.py (the demo), checked through its recording: robot, object, candidates."""
    record = tmp_path / "grasp.html"
    done = subprocess.run(
        [
            sys.executable,
            "apps/grasp.py",
            "--loop_once",
            "--object",
            "cylinder",
            "--touches",
            "0",
            "--max_time",
            "6",  # simulated s: to the approach, with the candidates and the chosen hand
            "--record",
            str(record),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    shot = tmp_path / "grasp.png"
    image = screenshot(record.as_uri(), shot)
    keep(shot, "grasp")
    assert_shows_a_scene(image, "grasp.py's recording")
    paths = recorded_paths(record.read_text())
    expected = ["/vhdrake/station", "/vhdrake/grasp/candidates", "/vhdrake/grasp/chosen"]
    assert_has_paths(paths, expected, "grasp.py")
