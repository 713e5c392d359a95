"""What every app's command line shares: argparse ``type=`` validators that say what they
expect, output paths checked before a run starts, atomic writes, and :func:`run_app`, which
turns a ``ValueError`` (or a missing file) into one error line and exit code 1 (``--debug``
shows the traceback). Usage errors (argparse) exit with code 2.

Validators raise ``argparse.ArgumentTypeError``, so argparse prints
``app.py: error: argument --resolution: expected an integer ≥ 1, got '0'``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from vhdrake.core.files import write_atomic

__all__ = [
    "add_debug_argument",
    "finite_float",
    "int_in_range",
    "nonnegative_float",
    "nonnegative_int",
    "one_line",
    "output_file",
    "port",
    "positive_duration",
    "positive_float",
    "positive_int",
    "run_app",
    "write_text_atomic",
]


def _number(text: str, kind: type, what: str):
    try:
        value = kind(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if kind is float and math.isnan(value):
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return value


def finite_float(text: str) -> float:
    """A finite number (no nan or inf)."""
    value = _number(text, float, "a finite number")
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0."""
    value = _number(text, float, "a finite number > 0")
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


def nonnegative_float(text: str) -> float:
    """A finite number ≥ 0 (e.g. a real-time rate, where 0 means as fast as possible)."""
    value = _number(text, float, "a finite number ≥ 0")
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"expected a finite number ≥ 0, got {text!r}")
    return value


def positive_duration(text: str) -> float:
    """A duration in s: a number > 0, ``inf`` allowed (run until stopped)."""
    value = _number(text, float, "a duration > 0 in s")
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a duration > 0 in s, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """An integer ≥ 1."""
    value = _number(text, int, "an integer ≥ 1")
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer ≥ 1, got {text!r}")
    return value


def nonnegative_int(text: str) -> int:
    """An integer ≥ 0 (counts, seeds)."""
    value = _number(text, int, "an integer ≥ 0")
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer ≥ 0, got {text!r}")
    return value


def int_in_range(lo: int, hi: int | None = None) -> Callable[[str], int]:
    """A validator for an integer in [lo, hi] (no upper bound if ``hi`` is None)."""
    what = f"an integer in [{lo}, {hi}]" if hi is not None else f"an integer ≥ {lo}"

    def check(text: str) -> int:
        value = _number(text, int, what)
        if value < lo or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return value

    check.__name__ = f"int_in_range_{lo}_{hi}"
    return check


def port(text: str) -> int:
    """A TCP port number in [1, 65535]."""
    value = _number(text, int, "a port number in [1, 65535]")
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port number in [1, 65535], got {text!r}")
    return value


def output_file(suffix: str = "", *, make_parents: bool = False) -> Callable[[str], Path]:
    """A validator for a file the app will write: it must end in ``suffix`` (if given), not be
    a directory, and its directory must exist (or, with ``make_parents``, be creatable: the
    nearest existing folder above it) and take a new file. Checked when the arguments are
    parsed, so a bad path fails before the run, not after it."""

    def check(text: str) -> Path:
        path = Path(text).expanduser()
        if suffix and not path.name.endswith(suffix):
            raise argparse.ArgumentTypeError(
                f"expected a file name ending in {suffix}, got {text!r}"
            )
        if path.is_dir():
            raise argparse.ArgumentTypeError(f"expected a file, got the directory {text!r}")
        parent = path.resolve().parent
        if make_parents:
            while not parent.exists() and parent != parent.parent:
                parent = parent.parent
        if not parent.is_dir():
            problem = "is not a directory" if parent.exists() else "does not exist"
            raise argparse.ArgumentTypeError(f"directory {str(parent)!r} {problem}")
        try:  # a real write: os.access says yes to root even where nothing can be created
            with tempfile.TemporaryFile(dir=parent):
                pass
            if path.exists() and not os.access(path, os.W_OK):
                raise PermissionError("permission denied")
        except OSError as err:
            reason = err.strerror or str(err)
            raise argparse.ArgumentTypeError(
                f"cannot write {text!r}: no file can be created in {str(parent)!r} ({reason})"
            ) from None
        return path

    check.__name__ = f"output_file{suffix}"
    return check


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically (:func:`vhdrake.core.files.write_atomic`), so no
    reader (and no interrupted run) ever leaves half a file."""
    write_atomic(path, text)


def one_line(err: BaseException | str) -> str:
    """An error message on one line (YAML and Drake messages span several)."""
    return " ".join(str(err).split()) or type(err).__name__


def add_debug_argument(parser: argparse.ArgumentParser) -> None:
    """``--debug``: show the traceback of a runtime error instead of one line (see
    :func:`run_app`)."""
    parser.add_argument(
        "--debug", action="store_true", help="show tracebacks instead of one-line errors"
    )


def run_app(main: Callable[[list[str] | None], int | None], argv: list[str] | None = None) -> int:
    """Run an app's ``main(argv)`` and return its exit code: 0 (or its own code) on success;
    1 with one line ``<app>: error: <message>`` on stderr for a ``ValueError``, a missing file
    or another OS error; 130 on Ctrl-C. With ``--debug`` in ``argv`` the exception propagates.
    argparse's usage errors keep their exit code 2."""
    argv = sys.argv[1:] if argv is None else list(argv)
    prog = Path(sys.argv[0]).name or "app"
    try:
        code = main(argv)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except (ValueError, OSError) as err:
        if "--debug" in argv:
            raise
        print(f"{prog}: error: {one_line(err)}", file=sys.stderr)
        return 1
    return code if isinstance(code, int) else 0
