"""The apps' Meshcat: one set of options, started on this machine only, recorded, kept alive.

Every Meshcat app calls :func:`add_meshcat_arguments` on its parser and then
:func:`meshcat_from_args`, :func:`start_recording` and :func:`finish_meshcat`:

- ``--meshcat_host`` (default ``localhost``: this machine only; ``'*'`` exposes it on every
  network interface, Drake's own default) and ``--meshcat_port`` (default: the first free port
  of 7000–7099);
- ``--record PATH.html``: Meshcat's animation recording is published and the scene saved as
  one static HTML file (written atomically) that replays the run in any browser without Python;
- ``--hold S``: with ``--loop_once``, keep serving Meshcat S seconds before exiting (for a
  browser to load the page, e.g. the browser tests).

On a remote machine, forward the port (``ssh -L 7000:localhost:7000 host``) rather than expose
it.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from pydrake.geometry import Meshcat, MeshcatParams

from vhdrake.core.cli import nonnegative_float, output_file, port, write_text_atomic

RECORDING_FPS = 30.0  # frames per second of ``--record``


def start_meshcat(host: str = "localhost", port: int | None = None) -> Meshcat:
    """A Meshcat server bound to ``host`` (default: this machine only; Drake's own default,
    ``"*"``, listens on every network interface) on ``port`` (None: the first free of
    7000–7099). Apps call this instead of ``StartMeshcat``.

    Raises:
        ValueError: Meshcat cannot listen there (the port is in use or the host unknown).
    """
    params = MeshcatParams(host=host)
    if port is not None:
        params.port = port
    try:
        return Meshcat(params)
    except RuntimeError as err:
        where = f"{host}:{port}" if port is not None else f"{host} (ports 7000-7099)"
        raise ValueError(
            f"--meshcat_port/--meshcat_host: Meshcat cannot listen on {where}; is the port in "
            f"use? ({err})"
        ) from None


def add_meshcat_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--meshcat_host``, ``--meshcat_port``, ``--record`` and ``--hold`` to ``parser``
    (the app must also have ``--loop_once``)."""
    group = parser.add_argument_group("Meshcat")
    group.add_argument(
        "--meshcat_host",
        default="localhost",
        help="address Meshcat listens on (default: %(default)s, this machine only; '*' exposes "
        "it on every network interface)",
    )
    group.add_argument(
        "--meshcat_port", type=port, default=None, help="port (default: first free of 7000-7099)"
    )
    group.add_argument(
        "--record",
        type=output_file(".html"),
        default=None,
        metavar="PATH.html",
        help="save the run as one HTML file that replays in any browser",
    )
    group.add_argument(
        "--hold",
        type=nonnegative_float,
        default=0.0,
        metavar="S",
        help="with --loop_once: keep serving Meshcat S seconds before exiting",
    )


def meshcat_wanted(args: argparse.Namespace) -> bool:
    """Whether the run needs Meshcat: interactive runs, recordings and ``--hold``."""
    return not args.loop_once or args.record is not None or args.hold > 0


def meshcat_from_args(args: argparse.Namespace, *, always: bool = False) -> Meshcat | None:
    """The app's Meshcat per its arguments (None for a headless ``--loop_once`` run, unless
    ``always``); prints its address."""
    if not (always or meshcat_wanted(args)):
        return None
    meshcat = start_meshcat(args.meshcat_host, args.meshcat_port)
    print(f"Meshcat: open {meshcat.web_url()} to watch", flush=True)
    return meshcat


def start_recording(meshcat: Meshcat | None, args: argparse.Namespace) -> None:
    """Start Meshcat's animation recording when ``--record`` was given."""
    if meshcat is not None and args.record is not None:
        meshcat.StartRecording(frames_per_second=RECORDING_FPS)


def save_recording(meshcat: Meshcat, path: str | Path) -> None:
    """Stop and publish the animation recording and write the scene as one static HTML file
    to ``path`` (atomically: a reader never sees half a file)."""
    meshcat.StopRecording()
    meshcat.PublishRecording()
    write_text_atomic(path, meshcat.StaticHtml())
    print(f"Recording: {path}", flush=True)


def finish_meshcat(meshcat: Meshcat | None, args: argparse.Namespace) -> None:
    """At the end of a run: save ``--record``, then serve until Ctrl-C (interactive runs) or
    for ``--hold`` seconds (``--loop_once``)."""
    if meshcat is None:
        return
    if args.record is not None:
        save_recording(meshcat, args.record)
    if not args.loop_once:
        serve_until_interrupted()
    elif args.hold > 0:
        serve_until_interrupted(args.hold)


def serve_until_interrupted(seconds: float | None = None) -> None:
    """Keep an app's Meshcat server alive until Ctrl-C, or for ``seconds`` if given."""
    if seconds is None:
        print("Serving Meshcat; press Ctrl-C to quit.", flush=True)
    else:
        print(f"Serving Meshcat for {seconds:g} s; press Ctrl-C to quit.", flush=True)
    end = float("inf") if seconds is None else time.monotonic() + seconds
    try:
        while time.monotonic() < end:
            time.sleep(min(0.2, max(0.0, end - time.monotonic())))
    except KeyboardInterrupt:
        pass
