#!/usr/bin/env python3
"""The README's pictures, made from the real apps: each app runs with ``--record PATH.html``,
and headless Chromium renders the recording's last state (the animation is dropped, so the
page shows the scene as the run left it) from a camera set here, into ``--out``/NAME.png.

Pictures (``--only`` picks some):

- ``station``: ARMAR-6 at the table with the object (``apps/view_station.py``);
- ``exploration``: a fingertip exploring a mug by next-best touch (``apps/explore.py``;
  Table 3.4 colours: contacts blue boxes with normals, path blue, estimate grey, object
  yellow, candidates red to green);
- ``estimate``: a wood block on the table: the head camera's cloud, one touch on its back and
  the fused GPIS estimate (grey) over the ground truth (yellow) (``apps/plan_grasps.py``);
- ``candidates``: the same run's grasp candidates, arrows along their approach coloured by
  their true P(FC): green > 0.8, red otherwise;
- ``grasp``: ARMAR-6 at the end of the grasp pipeline's run on a box, holding it lifted
  (``apps/grasp.py``; its verdict is printed: check it says "held").

Pictures of the same app run (the same arguments) share one run.

Needs Debian's ``chromium``. ``--quick`` uses the apps' quickest settings (fewer contacts and
candidates, a smaller window). Run time: about 2 minutes on 2 shared cores.
"""

from __future__ import annotations

import argparse
import base64
import re
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vhdrake.core import cli
from vhdrake.visualization.screenshot import CHROMIUM, screenshot, shows_a_scene

ROOT = Path(__file__).resolve().parents[1]
WINDOW = (1200, 800)  # px of each picture
QUICK_WINDOW = (600, 400)
CROP_TOP = 24  # px cut off the top: Meshcat's "Open Controls" bar
_BLOB = re.compile(r'data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"')
_FETCH = re.compile(r'fetch\("data:application/octet-binary;base64,[A-Za-z0-9+/=]+"\)[^;]*;')
CAMERA_PATH = "/Cameras/default/rotated/<object>"


@dataclass(frozen=True, kw_only=True)
class Picture:
    """One picture: the app run (``args``, plus ``quick_args`` with ``--quick``) and the
    camera, as ``eye`` and ``target`` in W (m), or None to keep the app's, moved ``zoom``
    times its distance towards the target."""

    name: str
    args: tuple[str, ...]
    quick_args: tuple[str, ...] = ()
    loop_once: bool = True  # False: the app serves after the run; it is stopped by Ctrl-C
    eye: tuple[float, float, float] | None = None
    target: tuple[float, float, float] | None = None
    zoom: float = 1.0
    hide: tuple[str, ...] = ()  # scene paths made invisible
    opacity: tuple[tuple[str, float], ...] = ()  # (scene path, opacity factor in [0, 1])
    timeout_s: float = 600.0
    show: tuple[str, ...] = field(default=())  # printed app lines starting with these


PLAN_GRASPS = ("apps/plan_grasps.py", "--object", "036_wood_block", "--num_candidates", "100")
PICTURES = (
    Picture(
        name="station",
        args=("apps/view_station.py",),
        eye=(1.25, -0.75, 1.35),
        target=(0.55, -0.05, 0.85),
    ),
    Picture(
        name="exploration",
        args=(
            "apps/explore.py",
            "--object",
            "025_mug",
            "--max_contacts",
            "12",
            "--realtime_rate",
            "0",
        ),
        quick_args=("--max_contacts", "5"),
        loop_once=False,
        zoom=0.4,
        show=(' "num_contacts"', ' "explored"'),
    ),
    Picture(
        name="estimate",
        args=PLAN_GRASPS,
        quick_args=("--standin", "--num_candidates", "32"),  # one run for both pictures
        zoom=0.6,
        hide=(
            "/vhdrake/grasps/candidates",
            "/vhdrake/grasps/hand",
            "/vhdrake/grasps/depth_points",
        ),
        show=("036_wood_block:",),
    ),
    Picture(
        name="candidates",
        args=PLAN_GRASPS,
        quick_args=("--standin", "--num_candidates", "32"),
        zoom=0.7,
        hide=("/vhdrake/grasps/depth_points", "/vhdrake/grasps/hand"),
        show=("labels:", "best candidate"),
    ),
    Picture(
        name="grasp",
        args=("apps/grasp.py", "--object", "box"),
        eye=(1.0, -0.8, 1.08),
        target=(0.45, -0.15, 0.95),
        hide=(
            "/vhdrake/grasp/candidates",
            "/vhdrake/grasp/chosen",
            "/vhdrake/grasp/estimate",
            "/vhdrake/grasp/visual_cloud",
            "/vhdrake/grasp/contacts",
        ),
        show=("Verdict:", "failure mode:"),
    ),
)
NAMES = tuple(p.name for p in PICTURES)


def _pack(value) -> bytes:
    """Minimal MessagePack (str, float, list, dict): the few Meshcat commands written here."""
    if isinstance(value, bool):
        return b"\xc3" if value else b"\xc2"
    if isinstance(value, str):
        data = value.encode()
        if len(data) > 255:
            raise ValueError(f"string of {len(data)} bytes: at most 255 are packed here")
        return (bytes([0xA0 | len(data)]) if len(data) < 32 else bytes([0xD9, len(data)])) + data
    if isinstance(value, float | int):
        return b"\xcb" + struct.pack(">d", float(value))
    if isinstance(value, list):
        return bytes([0x90 | len(value)]) + b"".join(_pack(v) for v in value)
    if isinstance(value, dict):
        items = b"".join(_pack(k) + _pack(v) for k, v in value.items())
        return bytes([0x80 | len(value)]) + items
    raise TypeError(f"cannot pack {type(value).__name__}")


def _fetch_statement(command: dict) -> str:
    blob = base64.b64encode(_pack(command)).decode()
    return (
        f'fetch("data:application/octet-binary;base64,{blob}")\n'
        "    .then(res => res.arrayBuffer())\n"
        "    .then(buffer => viewer.handle_command_bytearray(new Uint8Array(buffer)));\n"
    )


def _kind(data: bytes) -> str | None:
    """ "animation", "camera" (its position), "target" or None for a packed Meshcat command."""
    if _pack("set_animation") in data:
        return "animation"
    if _pack("set_target") in data:
        return "target"
    if _pack(CAMERA_PATH) in data and _pack("position") in data:
        return "camera"
    return None


def _vector(data: bytes) -> list[float]:
    """The 3-vector "value" of a packed set_target / set_property command."""
    i = data.index(_pack("value") + b"\x93") + len(_pack("value")) + 1
    out = []
    for _ in range(3):
        tag = data[i]
        if tag == 0xCB:
            out.append(struct.unpack(">d", data[i + 1 : i + 9])[0])
            i += 9
        elif tag == 0xCA:
            out.append(struct.unpack(">f", data[i + 1 : i + 5])[0])
            i += 5
        elif tag < 0x80 or tag >= 0xE0:  # positive / negative fixint
            out.append(float(tag if tag < 0x80 else tag - 256))
            i += 1
        else:
            raise ValueError(f"unexpected MessagePack tag {tag:#x} in a camera command")
    return out


def still_html(html: str, picture: Picture) -> str:
    """A Meshcat recording (``StaticHtml``) as a still of its last state, seen from
    ``picture``'s camera: the animation is dropped, the camera commands rewritten and
    ``picture.hide`` / ``picture.opacity`` applied.

    Raises:
        ValueError: ``html`` holds no Meshcat commands.
    """
    found: dict[str | None, list[bytes]] = {}
    drop = set()
    for match in _FETCH.finditer(html):
        data = base64.b64decode(_BLOB.search(match.group(0)).group(1))
        kind = _kind(data)
        found.setdefault(kind, []).append(data)
        if kind is not None:
            drop.add(match.group(0))
    if not found:
        raise ValueError("the recording holds no Meshcat commands: not a Meshcat StaticHtml")
    eye, target = _camera(found, picture)
    out = _FETCH.sub(lambda m: "" if m.group(0) in drop else m.group(0), html)
    # The camera last, after every fetched command (they resolve in order).
    camera = _fetch_statement(
        {"type": "set_property", "path": CAMERA_PATH, "property": "position", "value": eye}
    ) + _fetch_statement({"type": "set_target", "value": target})
    changes = [(path, "visible", False) for path in picture.hide]
    changes += [(path, "modulated_opacity", float(a)) for path, a in picture.opacity]
    for path, name, value in changes:
        for prefix in ("", "/drake"):  # Drake puts a relative path under /drake
            changed = {"type": "set_property", "path": prefix + path, "property": name}
            camera += _fetch_statement({**changed, "value": value})
    end = out.rindex("</script>", 0, out.index('<script id="embedded-json">'))
    return out[:end] + camera + out[end:]


def _camera(found: dict, picture: Picture) -> tuple[list[float], list[float]]:
    """Eye and target in three.js coordinates (x, z, −y of W)."""

    def three(p_W) -> list[float]:
        return [float(p_W[0]), float(p_W[2]), -float(p_W[1])]

    if picture.target is not None:
        target = three(picture.target)
    elif found.get("target"):
        target = _vector(found["target"][-1])
    else:
        target = [0.0, 0.0, 0.0]
    if picture.eye is not None:
        eye = three(picture.eye)
    elif found.get("camera"):
        eye = _vector(found["camera"][-1])
    else:
        eye = [3.0, 1.0, 0.0]  # Meshcat's default view, m
    t = np.asarray(target, float)
    eye = (t + picture.zoom * (np.asarray(eye, float) - t)).tolist()
    return eye, target


def run_app(picture: Picture, record: Path, quick: bool) -> list[str]:
    """Run ``picture``'s app to its end with ``--record record``; its output lines.

    Raises:
        RuntimeError: the app failed or wrote no recording.
    """
    args = [*picture.args, *(picture.quick_args if quick else ()), "--record", str(record)]
    if picture.loop_once:
        args.append("--loop_once")
    proc = subprocess.Popen(
        [sys.executable, *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    lines: list[str] = []
    end = time.monotonic() + picture.timeout_s
    try:
        for line in proc.stdout:
            lines.append(line.rstrip("\n"))
            if not picture.loop_once and line.startswith("Serving Meshcat"):
                proc.send_signal(signal.SIGINT)  # the recording is saved: stop serving
            if time.monotonic() > end:
                raise RuntimeError(f"{picture.args[0]} ran past {picture.timeout_s:g} s")
        code = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    stopped = not picture.loop_once and code == 130  # Ctrl-C while it served: as asked
    if (code != 0 and not stopped) or not record.is_file():
        tail = "\n".join(lines[-20:])
        raise RuntimeError(f"{' '.join(args)} failed (exit {code}):\n{tail}")
    return lines


def save_png(image: np.ndarray, path: Path) -> None:
    """``image`` ((H, W, 3) floats in [0, 1]) as a small PNG: 256 colours, optimised."""
    from PIL import Image

    rgb = Image.fromarray(np.round(255 * image).astype(np.uint8), "RGB")
    rgb.quantize(256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE).save(
        path, optimize=True
    )


def make_picture(
    picture: Picture,
    out: Path,
    quick: bool,
    window: tuple[int, int],
    recordings: Path | None = None,
    runs: dict | None = None,
) -> Path:
    """Run the app (or reuse the run in ``runs`` with the same arguments), render its
    recording's last state, write ``out/NAME.png``; returns it.

    Raises:
        RuntimeError: the app failed, or the picture shows no scene.
    """
    runs = {} if runs is None else runs
    key = (picture.args, picture.quick_args if quick else (), picture.loop_once)
    with tempfile.TemporaryDirectory(prefix=f"vhdrake_{picture.name}_") as tmp:
        if key not in runs:
            record = Path(tmp) / f"{picture.name}.html"
            lines = run_app(picture, record, quick)
            if recordings is not None:
                shutil.copy(record, recordings / record.name)
            runs[key] = (record.read_text(), lines)
        html, lines = runs[key]
        for line in lines:
            if line.startswith(picture.show):
                print(f"  {picture.name}: {line.strip()}", flush=True)
        still = Path(tmp) / "still.html"
        still.write_text(still_html(html, picture))
        tall = (window[0], window[1] + CROP_TOP)
        image = screenshot(still.as_uri(), Path(tmp) / "shot.png", tall, 12000, timeout=180)
        image = image[CROP_TOP:]  # without Meshcat's "Open Controls" bar
    why_not = shows_a_scene(image)
    if why_not is not None:
        raise RuntimeError(f"{picture.name}: the picture is {why_not}")
    path = out / f"{picture.name}.png"
    save_png(image, path)
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--out", type=Path, default=ROOT / "docs" / "images", help="folder (%(default)s)"
    )
    parser.add_argument(
        "--only", nargs="+", choices=NAMES, default=None, help="these pictures (default: all)"
    )
    parser.add_argument(
        "--quick", action="store_true", help=f"quickest app settings, {QUICK_WINDOW} px"
    )
    parser.add_argument(
        "--recordings",
        type=Path,
        default=None,
        help="also keep each app's --record HTML (replays the run) in this folder",
    )
    cli.add_debug_argument(parser)
    cli.add_standard_arguments(parser)
    args = parser.parse_args(argv)
    if CHROMIUM is None:
        parser.error("headless Chromium not found: install Debian's chromium")
    try:
        args.out.mkdir(parents=True, exist_ok=True)
        if args.recordings is not None:
            args.recordings.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        parser.error(f"--out/--recordings: cannot create the folder: {err}")
    chosen = [p for p in PICTURES if args.only is None or p.name in args.only]
    window = QUICK_WINDOW if args.quick else WINDOW
    start, runs = time.monotonic(), {}
    for i, picture in enumerate(chosen, 1):
        t = time.monotonic()
        command = " ".join((*picture.args, *(picture.quick_args if args.quick else ())))
        print(f"[{i}/{len(chosen)}] {picture.name}: {command}", flush=True)
        try:
            path = make_picture(picture, args.out, args.quick, window, args.recordings, runs)
        except (RuntimeError, subprocess.TimeoutExpired) as err:
            print(f"make_pictures: error: {err}", file=sys.stderr)
            return 1
        size_kb = path.stat().st_size / 1024
        print(f"  -> {path} ({size_kb:.0f} KB, {time.monotonic() - t:.0f} s)", flush=True)
    print(f"{len(chosen)} pictures in {time.monotonic() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
