"""apps/make_pictures.py: its arguments, the recording → still rewrite (the animation dropped,
the camera set), and, with headless Chromium, one real picture that is not blank."""

from __future__ import annotations

import base64
import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vhdrake.visualization.screenshot import CHROMIUM, shows_a_scene

ROOT = Path(__file__).resolve().parents[1]
APP = ROOT / "apps" / "make_pictures.py"
_spec = importlib.util.spec_from_file_location("make_pictures", APP)
make_pictures = importlib.util.module_from_spec(_spec)
sys.modules["make_pictures"] = make_pictures  # for its dataclass
_spec.loader.exec_module(make_pictures)


def _commands(html: str) -> list[dict]:
    msgpack = pytest.importorskip("msgpack")
    return [
        msgpack.unpackb(base64.b64decode(b), raw=False, strict_map_key=False)
        for b in re.findall(r'data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"', html)
    ]


def _run(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(APP), *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout
    )


def test_arguments():
    done = _run("--help")
    assert done.returncode == 0
    for name in make_pictures.NAMES:
        assert name in done.stdout
    assert set(make_pictures.NAMES) >= {"station", "exploration", "estimate", "candidates"}
    bad = _run("--only", "nonsense")
    assert bad.returncode == 2 and "invalid choice" in bad.stderr and "Traceback" not in bad.stderr


def test_still_html_drops_the_animation_and_sets_the_camera():
    from pydrake.geometry import Box, Rgba
    from pydrake.math import RigidTransform

    from vhdrake.visualization import start_meshcat

    meshcat = start_meshcat()
    meshcat.SetObject("/box", Box(0.1, 0.1, 0.1), Rgba(1, 0, 0, 1))
    meshcat.SetCameraPose([1.0, -1.0, 1.0], [0.0, 0.0, 0.0])
    meshcat.StartRecording(frames_per_second=10.0)
    for t in (0.0, 0.5, 1.0):
        meshcat.SetTransform("/box", RigidTransform([t, 0.0, 0.0]), t)
    meshcat.StopRecording()
    meshcat.PublishRecording()
    html = meshcat.StaticHtml()
    assert any(c.get("type") == "set_animation" for c in _commands(html))

    picture = make_pictures.Picture(name="x", args=("x.py",), zoom=0.5)
    still = _commands(make_pictures.still_html(html, picture))
    assert not any(c.get("type") == "set_animation" for c in still)
    cameras = [c for c in still if c.get("path") == make_pictures.CAMERA_PATH]
    targets = [c for c in still if c.get("type") == "set_target"]
    assert len(cameras) == 1 and len(targets) == 1
    # W (1, -1, 1) is three.js (1, 1, 1); halfway to the target at the origin.
    np.testing.assert_allclose(cameras[0]["value"], [0.5, 0.5, 0.5])
    np.testing.assert_allclose(targets[0]["value"], [0.0, 0.0, 0.0])

    fixed = make_pictures.Picture(name="x", args=("x.py",), eye=(2, 0, 1), target=(0, 0, 0.5))
    cameras = [c for c in _commands(make_pictures.still_html(html, fixed)) if "property" in c]
    np.testing.assert_allclose(cameras[-1]["value"], [2.0, 1.0, 0.0])
    with pytest.raises(ValueError, match="no Meshcat commands"):
        make_pictures.still_html("<html><script></script></html>", picture)


@pytest.mark.browser
@pytest.mark.timeout(90)
@pytest.mark.skipif(
    CHROMIUM is None,
    reason="headless Chromium not found: `make browser-test` installs Debian's chromium",
)
def test_one_quick_picture_is_not_blank(tmp_path):
    import matplotlib.image

    done = _run("--quick", "--only", "station", "--out", str(tmp_path), timeout=80)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "[1/1] station" in done.stdout
    image = matplotlib.image.imread(tmp_path / "station.png")[..., :3].astype(float)
    assert image.shape[:2] == make_pictures.QUICK_WINDOW[::-1]
    assert shows_a_scene(image) is None, shows_a_scene(image)
