"""What every app's command line shares: argparse ``type=`` validators that say what they
expect, output paths checked before a run starts, atomic writes, and :func:`run_app`, which
turns a ``ValueError`` (or a missing file) into one error line and exit code 1 (``--debug``
shows the traceback). Usage errors (argparse) exit with code 2.

:func:`add_standard_arguments` is the one call that gives an app the shared conventions:
``--help`` shows every default (:class:`DefaultsHelpFormatter`), ``--verbose`` (logging at
DEBUG instead of INFO, :func:`configure_logging`) and, for an app that takes object names,
``--list_objects`` (the names it accepts, grouped by set; :func:`object_listing`). This module
sits below ``vhdrake.objects`` (docs/ARCHITECTURE.md §1), so the app passes that package in.
:func:`check_resume` and :func:`resume_mismatch` (from ``vhdrake.core.resume``) refuse a
``--resume`` of another config, naming the fields that differ.

Validators raise ``argparse.ArgumentTypeError``, so argparse prints
``app.py: error: argument --resolution: expected an integer ≥ 1, got '0'``.
"""

from __future__ import annotations

import argparse
import copy
import math
import os
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

from vhdrake.core.files import write_atomic
from vhdrake.core.logs import configure_logging
from vhdrake.core.resume import check_resume, resume_mismatch

__all__ = [
    "DefaultsHelpFormatter",
    "OBJECT_GROUPS",
    "add_debug_argument",
    "add_list_objects",
    "add_standard_arguments",
    "add_verbose_argument",
    "check_resume",
    "configure_logging",
    "finite_float",
    "float_between",
    "int_in_range",
    "nonnegative_float",
    "nonnegative_int",
    "object_listing",
    "one_line",
    "output_file",
    "port",
    "positive_duration",
    "positive_float",
    "positive_int",
    "resume_mismatch",
    "run_app",
    "show_defaults",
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


def float_between(lo: float, hi: float) -> Callable[[str], float]:
    """A validator for a number in the open interval (lo, hi), e.g. an angle in deg."""
    what = f"a number in ({lo:g}, {hi:g})"

    def check(text: str) -> float:
        value = _number(text, float, what)
        if not lo < value < hi:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return value

    check.__name__ = f"float_between_{lo:g}_{hi:g}"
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


# --------------------------------------------------------------------------- --help defaults
def _shows_default(action: argparse.Action) -> bool:
    """Whether ``--help`` should state the action's default: an option (or optional
    positional) that takes a value and has a default worth saying (not None, not empty)."""
    if action.nargs == 0 or action.default is None or action.default is argparse.SUPPRESS:
        return False  # flags (store_true, --help, --verbose) and "not given" defaults
    if not action.option_strings and action.nargs not in (argparse.OPTIONAL, argparse.ZERO_OR_MORE):
        return False
    if isinstance(action.default, str | list | tuple) and len(action.default) == 0:
        return False
    return "%(default)" not in (action.help or "")  # the help already says it


class DefaultsHelpFormatter(argparse.HelpFormatter):
    """A help formatter that appends ``(default: X)`` to every option with a default (also
    those without a help text; lists shown space-separated, as they are typed). Combined with
    an app's own formatter (raw description, raw text) by :func:`show_defaults`."""

    def _get_help_string(self, action):
        text = action.help or ""
        if not _shows_default(action):
            return text
        return f"{text} (default: %(default)s)" if text else "(default: %(default)s)"

    def _format_action(self, action):
        if _shows_default(action):
            action = copy.copy(action)
            if isinstance(action.default, list | tuple):
                action.default = " ".join(str(v) for v in action.default)
            if not action.help:  # argparse skips the help column of an action without help
                action.help = "(default: %(default)s)"
        return super()._format_action(action)


def show_defaults(parser: argparse.ArgumentParser) -> None:
    """Make ``parser``'s ``--help`` show every default, keeping its formatter's other
    behaviour (e.g. a raw description)."""
    base = parser.formatter_class
    if isinstance(base, type) and issubclass(base, DefaultsHelpFormatter):
        return
    if base is argparse.HelpFormatter:
        parser.formatter_class = DefaultsHelpFormatter
    else:
        name = f"Defaults{getattr(base, '__name__', 'HelpFormatter')}"
        parser.formatter_class = type(name, (DefaultsHelpFormatter, base), {})


# --------------------------------------------------------------------------------- logging
class _VerboseAction(argparse.Action):
    def __init__(self, option_strings, dest, default=False, help=None):
        super().__init__(option_strings, dest, nargs=0, default=default, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, True)
        configure_logging(verbose=True)


def add_grasp_selection_arguments(parser: argparse.ArgumentParser) -> None:
    """``--any_approach``, ``--min_tilt`` (deg), ``--descend_to_contact`` (m),
    ``--pitch_fallback``, ``--priors``, ``--robust_pool`` and ``--footprint``: the grasp
    supervisor's choices, the scene priors,
    S4's robust pool and footprint grasps, shared by the apps that run the whole grasp
    pipeline (``apps/grasp.py``, ``apps/bench_execution.py``)."""
    parser.add_argument(
        "--any_approach",
        action="store_true",
        help="offer every candidate to the arm (default: top grasps only, as on the robot)",
    )
    parser.add_argument(
        "--min_tilt",
        type=float_between(0.0, 90.0),
        default=None,
        help="deg: also drop grasps within this angle of straight down (default: keep them)",
    )
    parser.add_argument(
        "--descend_to_contact",
        type=float_between(0.0, 0.2),
        default=None,
        help="m: descend through the grasp pose until the wrist F/T feels contact, at most this "
        "far beyond it, and grasp there (default: the descent ends at the trajectory's start)",
    )
    parser.add_argument(
        "--pitch_fallback",
        action="store_true",
        help="where the arm cannot reach the coordinated close's start pose (pitched back 25°), "
        "try half and then no wrist pitch (default: give the candidate up)",
    )
    parser.add_argument(
        "--priors", action="store_true", help="scene priors in S2 and the GPIS (not in the thesis)"
    )
    parser.add_argument(
        "--robust_pool",
        type=positive_int,
        default=1,
        help="S4 plans this many times the candidates and keeps the most robust on the estimate "
        "(PlannerParams.robust_pool; default 1: off, as in the thesis)",
    )
    parser.add_argument(
        "--footprint",
        action="store_true",
        help="S4 also plans footprint grasps (from above across the object's footprint, the "
        "palm low) and tries them first (not in the thesis)",
    )


def add_verbose_argument(parser: argparse.ArgumentParser) -> None:
    """``--verbose``: log at DEBUG instead of INFO (set while the arguments are parsed)."""
    parser.add_argument(
        "--verbose", action=_VerboseAction, help="log debug messages too (default: INFO and up)"
    )


# ---------------------------------------------------------------------------- --list_objects
# group key: (heading, names from the object library package ``vhdrake.objects``)
OBJECT_GROUPS: dict[str, tuple[str, Callable]] = {
    "validation": (
        "robot-validation labels (objects.ROBOT_VALIDATION_SET, thesis Table 4.6 masses)",
        lambda o: list(o.ROBOT_VALIDATION_SET),
    ),
    "primitives": ("primitives (objects.PRIMITIVES)", lambda o: o.list_objects("primitive")),
    "ycb": (
        "YCB objects (the numeric id or the short name works too, if unique)",
        lambda o: o.list_objects("ycb"),
    ),
    "test": ("test set (objects.TEST_SET_YCB, thesis Fig 4.5)", lambda o: list(o.TEST_SET_YCB)),
    "exploration": (
        "exploration set (objects.EXPLORATION_SET)",
        lambda o: list(o.EXPLORATION_SET),
    ),
    "training": ("training set (objects.TRAINING_SET_YCB)", lambda o: list(o.TRAINING_SET_YCB)),
}
LIBRARY_GROUPS = ("primitives", "ycb", "test", "exploration", "training")


def object_listing(
    objects,
    groups: Sequence[str] = LIBRARY_GROUPS,
    *,
    keywords: Sequence[str] = (),
    meshes: bool = True,
) -> str:
    """The text of ``--list_objects``: one name per line, each group under a ``# heading``
    line (so ``grep -v '^#'`` leaves the names). ``objects`` is the package
    ``vhdrake.objects``; ``groups`` keys of :data:`OBJECT_GROUPS`; ``keywords`` set names the
    app takes as one entry (e.g. ``test``); ``meshes``: mesh files are accepted too."""
    unknown = [g for g in groups if g not in OBJECT_GROUPS]
    if unknown:
        raise ValueError(f"groups: unknown {unknown}; expected some of {list(OBJECT_GROUPS)}")
    lines = []
    if meshes:
        suffixes = ", ".join(getattr(objects, "MESH_SUFFIXES", (".obj", ".stl", ".ply")))
        lines.append(f"# also any mesh file ({suffixes}, metres)")
    if keywords:
        lines += [f"# set names, each standing for its whole set: {len(keywords)}", *keywords]
    for key in groups:
        heading, names = OBJECT_GROUPS[key]
        names = list(names(objects))
        lines += [f"# {heading}: {len(names)}", *names]
    return "\n".join(lines) + "\n"


class _ListObjectsAction(argparse.Action):
    def __init__(self, option_strings, dest, listing=None, help=None):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, help=help)
        self.listing = listing

    def __call__(self, parser, namespace, values, option_string=None):
        sys.stdout.write(self.listing())
        sys.stdout.flush()
        parser.exit(0)


def add_list_objects(
    parser: argparse.ArgumentParser,
    objects,
    groups: Sequence[str] = LIBRARY_GROUPS,
    *,
    keywords: Sequence[str] = (),
    meshes: bool = True,
) -> None:
    """``--list_objects``: print the object names the app accepts (:func:`object_listing`)
    and exit 0, before any other argument is checked (like ``--help``)."""
    groups, keywords = tuple(groups), tuple(keywords)
    object_listing(objects, groups, keywords=keywords, meshes=meshes)  # fail at build, not use
    parser.add_argument(
        "--list_objects",
        action=_ListObjectsAction,
        listing=lambda: object_listing(objects, groups, keywords=keywords, meshes=meshes),
        help="print the object names this app accepts, grouped by set, and exit",
    )


def add_standard_arguments(
    parser: argparse.ArgumentParser,
    objects=None,
    groups: Sequence[str] = LIBRARY_GROUPS,
    *,
    keywords: Sequence[str] = (),
    meshes: bool = True,
) -> None:
    """The conventions every app shares, in one call: ``--help`` shows the defaults
    (:func:`show_defaults`), ``--verbose`` (:func:`add_verbose_argument`; logging is set up
    at INFO now, :func:`configure_logging`) and, if ``objects`` (the package
    ``vhdrake.objects``) is given, ``--list_objects`` (:func:`add_list_objects`)."""
    show_defaults(parser)
    configure_logging(verbose=False)
    add_verbose_argument(parser)
    if objects is not None:
        add_list_objects(parser, objects, groups, keywords=keywords, meshes=meshes)
