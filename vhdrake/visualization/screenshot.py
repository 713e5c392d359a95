"""Screenshots of Meshcat pages in headless Chromium (Debian's ``chromium``, WebGL through
SwiftShader on the CPU), checks that a screenshot shows a rendered scene, and the page's DOM
after it loaded (:func:`dump_dom`: e.g. the control panel's legend).

Used by the browser tests (``tests/test_browser.py``) and ``apps/make_pictures.py``. A page is
either a running app's Meshcat URL or a ``--record`` HTML file (``Path.as_uri()``).
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
WINDOW = (800, 600)  # px, width × height
VIRTUAL_TIME_MS = 8000  # ms of page time to load the scene and render
COLOURED = 0.15  # max − min channel of an object's pixel (Meshcat's background: < 0.05)
MIN_FOREGROUND = 0.005  # of the central region: "not blank"


def chromium_flags(
    window: tuple[int, int] = WINDOW, virtual_time_ms: int = VIRTUAL_TIME_MS
) -> tuple[str, ...]:
    """Command-line flags for a headless screenshot of ``window`` (width, height) px after
    ``virtual_time_ms`` ms of page time."""
    return (
        "--headless=new",
        "--no-sandbox",  # as root
        "--use-angle=swiftshader",  # WebGL on the CPU
        "--enable-unsafe-swiftshader",
        "--disable-gpu-sandbox",
        "--no-first-run",
        "--disable-background-networking",  # the sandbox has no network: no connection attempts
        "--disable-component-update",
        "--disable-sync",
        "--disable-quic",
        "--hide-scrollbars",
        f"--window-size={window[0]},{window[1]}",
        f"--virtual-time-budget={virtual_time_ms}",
    )


def screenshot(
    url: str,
    path: Path,
    window: tuple[int, int] = WINDOW,
    virtual_time_ms: int = VIRTUAL_TIME_MS,
    timeout: float = 50.0,
) -> np.ndarray:
    """Headless Chromium's screenshot of ``url`` saved to ``path`` (PNG); returns it as
    (H, W, 3) floats in [0, 1].

    Raises:
        RuntimeError: Chromium is not installed or wrote no screenshot of ``window``'s size.
    """
    import matplotlib.image

    if CHROMIUM is None:
        raise RuntimeError("headless Chromium not found (Debian: apt-get install chromium)")
    path = Path(path)
    profile = path.with_suffix(".profile")
    path.unlink(missing_ok=True)
    done = subprocess.run(
        [
            CHROMIUM,
            *chromium_flags(window, virtual_time_ms),
            f"--user-data-dir={profile}",
            f"--screenshot={path}",
            url,
        ],
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    shutil.rmtree(profile, ignore_errors=True)
    if not path.is_file():
        raise RuntimeError(f"no screenshot of {url}: {done.stderr[-2000:]}")
    image = matplotlib.image.imread(path)[..., :3].astype(float)
    if image.shape[:2] != (window[1], window[0]):
        raise RuntimeError(f"screenshot of {url} is {image.shape[:2]}, not {window[::-1]}")
    return image


def dump_dom(
    url: str,
    profile: Path,
    window: tuple[int, int] = WINDOW,
    virtual_time_ms: int = VIRTUAL_TIME_MS,
    timeout: float = 50.0,
) -> str:
    """The HTML of ``url``'s DOM after ``virtual_time_ms`` ms of page time in headless
    Chromium (for a Meshcat page: its scene and the control panel the server sent). ``profile``:
    a scratch folder for Chromium's profile (removed afterwards).

    Raises:
        RuntimeError: Chromium is not installed or printed no DOM.
    """
    if CHROMIUM is None:
        raise RuntimeError("headless Chromium not found (Debian: apt-get install chromium)")
    done = subprocess.run(
        [
            CHROMIUM,
            *chromium_flags(window, virtual_time_ms),
            f"--user-data-dir={profile}",
            "--dump-dom",
            url,
        ],
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    shutil.rmtree(profile, ignore_errors=True)
    if "<html" not in done.stdout:
        raise RuntimeError(f"no DOM of {url}: {done.stderr[-2000:]}")
    return done.stdout


def foreground_fraction(image: np.ndarray) -> float:
    """Share of the central region (middle 60 % × 60 %) covered by the scene's objects: coloured
    pixels (Meshcat's sky, grid and shadow are grey) in solid patches (a 5 × 5 erosion drops
    the thin axes and grid lines)."""
    from scipy import ndimage

    h, w = image.shape[:2]
    centre = image[int(0.2 * h) : int(0.8 * h), int(0.2 * w) : int(0.8 * w)]
    coloured = centre.max(axis=-1) - centre.min(axis=-1) > COLOURED
    return float(np.mean(ndimage.binary_erosion(coloured, structure=np.ones((5, 5)))))


def is_meshcat_sky(image: np.ndarray) -> bool:
    """Whether the top right (below "Open Controls") shows Meshcat's grey sky, rendered by
    WebGL: an error page or a blank canvas is white, black or coloured there."""
    h, w = image.shape[:2]
    sky = image[int(0.06 * h) : int(0.16 * h), int(0.88 * w) :]
    saturation = float(np.mean(sky.max(axis=-1) - sky.min(axis=-1)))
    return saturation < 0.08 and 0.5 < float(sky.mean()) < 0.95


def shows_a_scene(image: np.ndarray) -> str | None:
    """None when ``image`` is a rendered Meshcat page with objects in its centre; otherwise
    why not."""
    if not is_meshcat_sky(image):
        return "not a rendered Meshcat page"
    share = foreground_fraction(image)
    if share <= MIN_FOREGROUND:
        return f"blank ({share:.1%} of the centre drawn)"
    return None
