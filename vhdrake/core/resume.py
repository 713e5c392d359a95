"""``--resume`` of a benchmark: does a results file of ``vhdrake.experiments.runner`` (JSON
lines with ``task`` and ``result``) hold runs of this config? :func:`check_resume` refuses
one that does not, naming the task fields or worker settings that differ
(:func:`resume_mismatch`); the apps reach both through ``vhdrake.core.cli``.
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Iterable
from pathlib import Path

from vhdrake.core.files import write_atomic


def _canonical(value) -> str:
    return json.dumps(value, sort_keys=True, default=str)


def resume_mismatch(old: Iterable[dict], new: Iterable[dict], limit: int = 3) -> str | None:
    """Why tasks already finished (``old``, their JSON forms) do not belong to this run's
    tasks (``new``): None if every old task is one of the new ones (resuming the same config,
    or extending it), else ``"field: X there, Y here; ..."`` for each field whose old values
    are not all among the new ones (at most ``limit`` values shown per side)."""
    old, new = list(old), list(new)
    new_keys = {_canonical(t) for t in new}
    stray = [t for t in old if _canonical(t) not in new_keys]
    if not stray:
        return None
    parts = []
    for field in sorted({k for t in old + new for k in t}):
        there = dict.fromkeys(_canonical(t.get(field)) for t in stray)
        here = dict.fromkeys(_canonical(t.get(field)) for t in new)
        if set(there) <= set(here):
            continue

        def show(values):
            values = list(values)
            text = ", ".join(values[:limit])
            return text + (f" … ({len(values)} values)" if len(values) > limit else "")

        parts.append(f"{field}: {show(there)} there, {show(here) or 'none'} here")
    if not parts:  # the same values, combined differently
        parts.append(f"{len(stray)} finished tasks are not tasks of this run")
    return "; ".join(parts)


def _finished_tasks(records_path: Path) -> list[dict]:
    """The JSON forms of the finished tasks in a results file of
    ``vhdrake.experiments.runner`` (JSON lines with ``task`` and ``result``); torn lines and
    failed tasks are skipped (the runner reruns those)."""
    if not records_path.is_file():
        return []
    tasks = []
    for line in records_path.read_text().splitlines():
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(record, dict) and "result" in record and isinstance(record.get("task"), dict):
            tasks.append(record["task"])
    return tasks


def check_resume(
    parser: argparse.ArgumentParser,
    records_path: str | os.PathLike,
    tasks: Iterable,
    settings: dict | None = None,
    *,
    resume: bool,
) -> None:
    """Refuse (``parser.error``: one line, exit code 2) to ``--resume`` a run of another
    config, naming what differs: a finished task in ``records_path`` (the runner's results
    file) that is no task of this run (:func:`resume_mismatch`), or ``settings`` (what the
    workers run with besides the task, e.g. their keyword arguments) other than those stored
    beside the file (``<records_path>.settings.json``). Then stores ``settings`` there, so
    the next resume can check them. Call it before the run starts."""
    records_path = Path(records_path)
    side = records_path.with_name(records_path.name + ".settings.json")
    settings = json.loads(_canonical(settings or {}))
    if resume:
        new = [t if isinstance(t, dict) else t.to_dict() for t in tasks]
        problem = resume_mismatch(_finished_tasks(records_path), new)
        if problem is None and side.is_file():
            try:
                old = json.loads(side.read_text())
            except json.JSONDecodeError:
                old = None  # unreadable: not ours to judge; it is rewritten below
            if isinstance(old, dict) and old != settings:
                keys = sorted(k for k in {*old, *settings} if old.get(k) != settings.get(k))
                problem = "; ".join(
                    f"{k}: {_canonical(old.get(k))} there, {_canonical(settings.get(k))} here"
                    for k in keys
                )
        if problem is not None:
            parser.error(
                f"--resume: {str(records_path)!r} holds runs of another config ({problem}); "
                "resume with the same arguments, or drop --resume to start over"
            )
    write_atomic(side, json.dumps(settings, indent=1, sort_keys=True) + "\n")
