"""What every app in ``apps/`` promises on its command line (issue 14): ``--help`` exits 0 and
states every default, ``--verbose`` is accepted and switches the log to DEBUG (INFO without
it), an app that takes object names has ``--list_objects`` (the names it accepts, grouped by
set, exit 0), and no app waits for keyboard input.

Each app runs once in a subprocess under a small probe (:data:`PROBE`) that runs the app as
``__main__``, stops it at its first ``parse_args`` and checks that parser: ``--help`` and
``--list_objects`` as a user would type them (argparse exits inside the probe),
``--verbose`` with the required arguments waived. The probes of the selected apps run two at
a time (under pytest-xdist each test runs its own); all of them take about 15 s.
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
APPS = sorted(p.name for p in (ROOT / "apps").glob("*.py") if not p.name.startswith("_"))
PROBE_TIMEOUT = 120  # s: importing an app (Drake, torch) takes 1–3 s

# Apps whose files belong to another owner and still lack the shared conventions
# (cli.add_standard_arguments); strict, so each entry must go once its app has them.
PENDING: dict[str, str] = {}  # app -> why it is expected to fail (strict xfail)

PROBE = r"""
import argparse, contextlib, io, json, logging, runpy, sys
from pathlib import Path

app, report_path = sys.argv[1], sys.argv[2]
sys.argv = [app]
sys.path.insert(0, str(Path(app).parent))
found = []


class Stop(BaseException):
    pass


original = argparse.ArgumentParser.parse_args


def grab(self, args=None, namespace=None):
    found.append(self)
    raise Stop


argparse.ArgumentParser.parse_args = grab
try:
    runpy.run_path(app, run_name="__main__")
except Stop:
    pass
argparse.ArgumentParser.parse_args = original
report = {"parsed": bool(found)}
if found:
    parser = found[0]

    def run(argv):
        out, err = io.StringIO(), io.StringIO()
        code = None
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                parser.parse_args(argv)
            except SystemExit as e:
                code = e.code
        return {"code": code, "stdout": out.getvalue(), "stderr": err.getvalue()}

    options = sorted(parser._option_string_actions)
    report["options"] = options
    report["help"] = run(["--help"])
    report["defaults"] = []
    for action in parser._actions:
        default = action.default
        if (not action.option_strings or action.nargs == 0 or default is None
                or default is argparse.SUPPRESS or default in ("", [], ())):
            continue
        many = isinstance(default, (list, tuple))
        text = " ".join(str(v) for v in default) if many else str(default)
        formatter = parser._get_formatter()
        formatter.add_argument(action)
        shown = "".join(formatter.format_help().split())  # help wraps long values anywhere
        report["defaults"].append({"option": action.option_strings[-1], "default": text,
                                   "shown": "".join(text.split()) in shown})
    if "--list_objects" in options:
        report["list_objects"] = run(["--list_objects"])
    if "--verbose" in options:
        for action in parser._actions:
            action.required = False
        before = logging.getLogger("vhdrake").getEffectiveLevel()
        report["verbose"] = run(["--verbose"])
        report["log_levels"] = {
            "before": before,
            "vhdrake": logging.getLogger("vhdrake").getEffectiveLevel(),
            "app": logging.getLogger("__main__").getEffectiveLevel(),
        }
Path(report_path).write_text(json.dumps(report))
"""


def _probe(app: str) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "report.json"
        done = subprocess.run(
            [sys.executable, "-c", PROBE, f"apps/{app}", str(report)],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=PROBE_TIMEOUT,
        )
        assert done.returncode == 0 and report.exists(), done.stderr[-3000:]
        return json.loads(report.read_text())


@pytest.fixture(scope="module")
def probes(request):
    """``app -> Future`` of its probe report, for the apps this session selected; run two at
    a time, or each in its own test under pytest-xdist (its workers already run in
    parallel)."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        yield None
        return
    selected = set()
    for item in request.session.items:
        callspec = getattr(item, "callspec", None)
        if item.module is request.module and callspec is not None and "app" in callspec.params:
            selected.add(callspec.params["app"])
    with ThreadPoolExecutor(2) as pool:
        yield {app: pool.submit(_probe, app) for app in sorted(selected)}


@pytest.fixture
def report(app, probes) -> dict:
    return _probe(app) if probes is None or app not in probes else probes[app].result()


def _params():
    params = []
    for a in APPS:
        if a in PENDING:
            params.append(pytest.param(a, marks=pytest.mark.xfail(strict=True, reason=PENDING[a])))
        else:
            params.append(a)
    return params


def takes_objects(options) -> bool:
    """Whether the app takes object names (``--object``, ``--objects``, ``--plot_object``…)."""
    suffixes = ("-object", "_object", "-objects", "_objects")
    return any(o.endswith(suffixes) and o != "--list_objects" for o in options)


@pytest.mark.parametrize("app", _params())
def test_help_exits_0_and_shows_the_defaults(app, report):
    assert report["parsed"], f"{app} parses no arguments"
    assert report["help"]["code"] in (0, None) and "usage:" in report["help"]["stdout"]
    missing = [f"{d['option']} (default {d['default']!r})" for d in report["defaults"]]
    missing = [m for m, d in zip(missing, report["defaults"], strict=True) if not d["shown"]]
    assert not missing, f"{app} --help does not show the default of " + ", ".join(missing)


@pytest.mark.parametrize("app", _params())
def test_verbose_is_accepted_and_logs_debug(app, report):
    import logging

    assert "--verbose" in report["options"], f"{app} has no --verbose"
    assert report["verbose"]["code"] is None, report["verbose"]["stderr"][-2000:]
    levels = report["log_levels"]
    assert levels["before"] == logging.INFO, "without --verbose the log is at INFO"
    assert levels["vhdrake"] == levels["app"] == logging.DEBUG


@pytest.mark.parametrize("app", _params())
def test_list_objects_where_the_app_takes_objects(app, report):
    if not takes_objects(report["options"]):
        assert "--list_objects" not in report["options"], "lists objects it does not take"
        return
    assert "--list_objects" in report["options"], f"{app} takes objects but has no --list_objects"
    done = report["list_objects"]
    assert done["code"] == 0, done["stderr"][-2000:]
    lines = done["stdout"].splitlines()
    names = [line for line in lines if line and not line.startswith("#")]
    assert names and any(line.startswith("# ") for line in lines), done["stdout"][:500]
    from vhdrake import objects

    known = set(objects.list_objects()) | set(objects.ROBOT_VALIDATION_SET)
    known |= {"test", "training", "primitives", "validation"}  # set names some apps take
    assert set(names) <= known, sorted(set(names) - known)
    assert all(" " not in n for n in names), "one name per line"


@pytest.mark.parametrize("app", APPS)
def test_no_app_waits_for_keyboard_input(app):
    tree = ast.parse((ROOT / "apps" / app).read_text())
    calls = [
        node.lineno
        for node in ast.walk(tree)
        if isinstance(node, ast.Call)
        and isinstance(node.func, ast.Name)
        and node.func.id in ("input", "breakpoint")
    ]
    assert not calls, f"{app} calls input()/breakpoint() at lines {calls}"
