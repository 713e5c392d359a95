"""What the library logs (``logging.getLogger(__name__)``, shown by every app at INFO and with
``--verbose`` at DEBUG; vhdrake/core/logs.py): the grasp supervisor's mode changes, the touch
supervisor's notes, and a benchmark task that fails."""

from __future__ import annotations

import json
import logging
from dataclasses import replace

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from test_grasp_supervisor import _supervisor, ball, robot  # noqa: F401 (fixtures)

from vhdrake.core.contact import Contact
from vhdrake.experiments import runner
from vhdrake.systems.supervisors import touch_supervisor
from vhdrake.systems.supervisors.grasp_status import GraspMode
from vhdrake.systems.supervisors.touch_status import SupervisorStatus, TouchRecord


class FailingWorker:
    """Fails on negative numbers, squares the others."""

    def run(self, task):
        if task["x"] < 0:
            raise ValueError("x: negative")
        return {"y": task["x"] ** 2}


@pytest.mark.parametrize("progress", [False, True])
def test_a_failed_task_is_a_warning_naming_the_task_and_the_error(tmp_path, caplog, progress):
    caplog.set_level(logging.INFO, logger="vhdrake")
    records = runner.run_tasks(
        [{"x": 2}, {"x": -3}],
        f"{__name__}:FailingWorker",
        tmp_path / "runs.jsonl",
        num_workers=0,
        progress=progress,
    )
    assert [("result" in r) for r in records] == [True, False]
    (warning,) = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert warning.name == "vhdrake.experiments.runner"
    assert warning.getMessage() == f"task failed: {json.dumps({'x': -3})}: ValueError: x: negative"


def test_resuming_says_what_is_left(tmp_path, caplog):
    out = tmp_path / "runs.jsonl"
    runner.run_tasks([{"x": 1}], f"{__name__}:FailingWorker", out, num_workers=0, progress=False)
    caplog.set_level(logging.INFO, logger="vhdrake")
    runner.run_tasks(
        [{"x": 1}, {"x": 2}],
        f"{__name__}:FailingWorker",
        out,
        num_workers=0,
        resume=True,
        progress=False,
    )
    assert "runs: 1 of 2 tasks done already, 1 to run" in caplog.messages


def test_grasp_supervisor_logs_each_mode_change(robot, ball, caplog):  # noqa: F811
    plant, reach = robot
    est, _ = ball
    dut, sim, ctx = _supervisor(plant, reach, est, [], [])
    dut.GetInputPort("touch_status").FixValue(
        ctx, AbstractValue.Make(SupervisorStatus(mode="done"))
    )
    dut.GetInputPort("planner_status").FixValue(ctx, AbstractValue.Make("no candidates"))
    caplog.set_level(logging.INFO, logger="vhdrake")
    sim.AdvanceTo(0.2)
    s = dut.status_output_port().Eval(ctx)
    assert s.mode is GraspMode.DONE
    logged = [
        r.getMessage()
        for r in caplog.records
        if r.name == "vhdrake.systems.supervisors.grasp_supervisor"
    ]
    expected = [
        f"{c.time:.2f} s: grasp {c.entered.value.upper()}" + (f": {c.note}" if c.note else "")
        for c in s.log
    ]
    assert logged == expected  # one INFO line per recorded transition, none else
    assert logged[-1].endswith("s: grasp DONE: planner: no candidates")
    assert all(r.levelno == logging.INFO for r in caplog.records)


def test_touch_supervisor_notes_say_what_happened():
    note = touch_supervisor._note
    approach = SupervisorStatus(mode="approach", touches=(TouchRecord(None, None, None),))
    hit = Contact(p_W=np.array([0.6, -0.2, 0.95]), n_W=np.array([0.0, 0.0, 1.0]), time=8.5)
    touched = replace(approach.touches[-1], contact=hit)
    retreat = replace(approach, mode="retreat", touches=(touched,))
    assert note(approach, retreat) == ": contact at [0.6, -0.2, 0.95] m"
    assert note(approach, replace(retreat, misses=1)) == ": a miss at [0.6, -0.2, 0.95] m"
    missed = replace(approach, mode="retreat", misses=1)
    assert note(approach, missed) == ": a miss, no contact"
    done = replace(approach, mode="done", reason="touches done")
    assert note(replace(approach, mode="plan"), done) == ": touches done"
    assert note(approach, replace(approach, mode="settle")) == ""
