"""vhdrake.experiments.runner: incremental JSONL results, resume, errors per task, Ray actors."""

import json
import os

import pytest

from vhdrake.experiments import runner
from vhdrake.experiments.tasks import CandidateTask, ExplorationTask


class SquareWorker:
    """A toy worker: counts its builds (one per actor) and squares numbers."""

    builds = 0

    def __init__(self, offset=0):
        SquareWorker.builds += 1
        self.offset = offset

    def run(self, task):
        if task["x"] < 0:
            raise ValueError("x: negative")
        return {"y": task["x"] ** 2 + self.offset}


def test_in_process_results_resume_and_errors(tmp_path):
    out = tmp_path / "runs.jsonl"
    tasks = [{"x": i} for i in range(5)] + [{"x": -1}, {"x": 2}]  # one bad, one duplicate
    SquareWorker.builds = 0
    records = runner.run_tasks(
        tasks, f"{__name__}:SquareWorker", out, {"offset": 1}, num_workers=0, progress=False
    )
    assert SquareWorker.builds == 1  # built once, reused for every task
    ok = {r["task"]["x"]: r["result"]["y"] for r in records if "result" in r}
    assert ok == {i: i * i + 1 for i in range(5)}
    (bad,) = [r for r in records if "error" in r]
    assert "x: negative" in bad["error"]
    # Interrupted run: keep two finished lines plus a torn one, then resume.
    lines = out.read_text().splitlines()
    out.write_text("\n".join(lines[:2]) + "\n" + lines[2][: len(lines[2]) // 2])
    records = runner.run_tasks(
        tasks[:5],
        f"{__name__}:SquareWorker",
        out,
        {"offset": 1},
        num_workers=0,
        resume=True,
        progress=False,
    )
    assert sorted(r["task"]["x"] for r in records) == list(range(5))
    assert all(json.loads(line) for line in out.read_text().splitlines())
    # Without resume the file is replaced.
    records = runner.run_tasks(
        [{"x": 7}], f"{__name__}:SquareWorker", out, num_workers=0, progress=False
    )
    assert [r["result"]["y"] for r in records] == [49]


def test_in_task_order_sorts_results_by_task_and_splits_errors():
    tasks = [{"x": 3}, {"x": -1}, {"x": 1}, {"x": 3}]  # a duplicate counts once
    key = runner.task_key
    records = [  # as they finished: out of order, plus a record of another task
        {"key": key({"x": 1}), "task": {"x": 1}, "result": {"y": 1}},
        {"key": key({"x": 9}), "task": {"x": 9}, "result": {"y": 81}},
        {"key": key({"x": -1}), "task": {"x": -1}, "error": "ValueError: x: negative"},
        {"key": key({"x": 3}), "task": {"x": 3}, "result": {"y": 9}},
    ]
    results, errors = runner.in_task_order(records, tasks)
    assert results == [{"y": 9}, {"y": 1}]
    assert errors == [dict(task={"x": -1}, error="ValueError: x: negative")]
    assert runner.in_task_order([], tasks) == ([], [])


def test_bad_worker_spec(tmp_path):
    with pytest.raises(ValueError, match="worker"):
        runner.load_worker("no_colon_here")


def test_ray_actors(tmp_path):
    pytest.importorskip("ray")
    out = tmp_path / "runs.jsonl"
    tasks = [{"x": i} for i in range(6)]
    records = runner.run_tasks(
        tasks, "tests.test_exploration_runner:SquareWorker", out, num_workers=2, progress=False
    )
    assert sorted(r["result"]["y"] for r in records) == [i * i for i in range(6)]


class PidWorker:
    """A toy worker that reports its process; ``{"die": True}`` ends the process."""

    def run(self, task):
        if task.get("die"):
            os._exit(1)
        return {"pid": os.getpid(), "x": task["x"]}


def test_ray_actors_are_recycled_and_a_dead_actor_is_replaced(tmp_path):
    pytest.importorskip("ray")
    out = tmp_path / "runs.jsonl"
    tasks = [{"x": 0}, {"x": 1}, {"x": 2}, {"x": 3, "die": True}, {"x": 4}, {"x": 5}]
    records = runner.run_tasks(
        tasks,
        "tests.test_exploration_runner:PidWorker",
        out,
        num_workers=1,
        progress=False,
        recycle_every=2,
    )
    by_x = {r["task"]["x"]: r for r in records}
    assert sorted(by_x) == [0, 1, 2, 3, 4, 5]
    assert "error" in by_x[3] and "result" not in by_x[3]
    pids = [by_x[x]["result"]["pid"] for x in (0, 1, 2, 4, 5)]
    # Tasks 0-1 on the first actor, 2 on the second (3 kills it), 4-5 on the third.
    assert pids[0] == pids[1] != pids[2] != pids[3] == pids[4]
    assert os.getpid() not in pids
    with pytest.raises(ValueError, match="recycle_every"):
        runner.run_tasks(tasks, "tests.test_exploration_runner:PidWorker", out, recycle_every=0)


class TaskTypeWorker:
    """A toy worker that reports the type of the task it was handed."""

    def run(self, task):
        return {"type": type(task).__name__, "seed": task.seed}


def test_task_json_form_keeps_the_keys_of_the_old_dicts():
    # The dicts the apps built before tasks were dataclasses, and the keys of their results.
    old = [
        ({"object": "box", "strategy": "gpv", "seed": 3}, ExplorationTask),
        ({"object": "box", "strategy": "igef", "seed": 0, "igef": {}}, ExplorationTask),
        ({"object": "box", "strategy": "igef", "seed": 1, "igef": {"mu3": 0.08}}, ExplorationTask),
        (
            {
                "object": "013_apple",
                "orientation": 2,
                "seed": 0,
                "num_candidates": 200,
                "n_samples": 16,
            },
            CandidateTask,
        ),
        (
            {
                "object": "013_apple",
                "orientation": 0,
                "seed": 0,
                "num_candidates": 200,
                "n_samples": 16,
                "plan_on": "ground_truth",
                "inputs": "standin",
            },
            CandidateTask,
        ),
    ]
    for data, cls in old:
        task = cls(**data)
        assert task.to_dict() == data
        assert runner.task_key(task) == runner.task_key(data)
        assert cls.from_dict(data) == task and cls.from_dict(task) is task
    assert ExplorationTask(object="box", strategy="rnd", seed=0).igef is None


def test_task_errors_name_the_bad_input():
    with pytest.raises(ValueError, match="unknown keys \\['speed'\\]"):
        ExplorationTask.from_dict({"object": "box", "strategy": "rnd", "seed": 0, "speed": 1})
    with pytest.raises(ValueError, match="strategy"):
        ExplorationTask(object="box", strategy="greedy", seed=0)
    base = dict(object="box", orientation=0, seed=0, num_candidates=8, n_samples=4)
    with pytest.raises(ValueError, match="inputs"):
        CandidateTask(**base, inputs="camera")
    with pytest.raises(ValueError, match="plan_on"):
        CandidateTask(**base, plan_on="mesh")
    with pytest.raises(ValueError, match="num_candidates"):
        CandidateTask(**(base | {"num_candidates": -1}))
    with pytest.raises(TypeError, match="task"):
        runner.task_key(3)


def test_dataclass_tasks_reach_the_worker_and_resume_old_files(tmp_path):
    out = tmp_path / "runs.jsonl"
    old = {"object": "box", "strategy": "rnd", "seed": 0}  # a result written from a dict task
    out.write_text(json.dumps({"key": runner.task_key(old), "task": old, "result": {}}) + "\n")
    tasks = [ExplorationTask(object="box", strategy="rnd", seed=s) for s in range(3)]
    records = runner.run_tasks(
        tasks, f"{__name__}:TaskTypeWorker", out, num_workers=0, resume=True, progress=False
    )
    assert len(records) == 3 and records[0]["result"] == {}  # seed 0 was not run again
    assert [r["result"] for r in records[1:]] == [
        {"type": "ExplorationTask", "seed": s} for s in (1, 2)
    ]
    assert [r["task"] for r in records] == [t.to_dict() for t in tasks]


def test_bench_exploration_app_smoke(tmp_path):
    """The benchmark app end to end, in-process workers, one short run per strategy."""
    import subprocess
    import sys
    from pathlib import Path

    app = Path(__file__).resolve().parents[1] / "apps" / "bench_exploration.py"
    out = tmp_path / "bench.json"
    subprocess.run(
        [
            sys.executable,
            str(app),
            "--json",
            str(out),
            "--objects",
            "sphere",
            "--runs",
            "1",
            "--workers",
            "0",
        ],
        check=True,
        capture_output=True,
        text=True,
        timeout=300,
    )
    report = json.loads(out.read_text())
    assert report["total_runs"] == 3 and not report["failed_runs"]
    table = report["table_3_5"]["overall"]
    assert set(table) == {"rnd", "gpv", "igef"}
    assert all(table[s]["distance"] > 0 for s in table)
    assert (tmp_path / "bench_progress.png").stat().st_size > 1000
    assert (tmp_path / "bench_distance_vs_area.png").stat().st_size > 1000
    assert len(runner.read_results(tmp_path / "bench.runs.jsonl")) == 3


@pytest.mark.parametrize(
    "args, message",
    [
        (["--radius_min", "-0.1"], "--radius_min: expected a positive length"),
        (["--sweep", "--sweep_objects", "box"], "--sweep_objects: ['box'] are not among"),
        (["--objects", "no_such_object"], "--objects"),
    ],
)
def test_bench_exploration_app_bad_arguments(tmp_path, args, message):
    import subprocess
    import sys
    from pathlib import Path

    app = Path(__file__).resolve().parents[1] / "apps" / "bench_exploration.py"
    base = ["--json", str(tmp_path / "b.json"), "--objects", "sphere", "--workers", "0"]
    done = subprocess.run(
        [sys.executable, str(app), *base, *args], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 2 and message in done.stderr
    assert not (tmp_path / "b.runs.jsonl").exists()


def test_tune_exploration_app(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    app = Path(__file__).resolve().parents[1] / "apps" / "tune_exploration.py"
    out = tmp_path / "tune.json"
    base = [sys.executable, str(app), "--json", str(out), "--objects", "sphere", "--workers", "0"]
    done = subprocess.run(
        [*base, "--seeds", "1", "--variants", '[{}, {"sigma1": 0.045}]'],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    rows = json.loads(out.read_text())["variants"]
    assert [r["igef"] for r in rows] == [{}, {"sigma1": 0.045}]
    assert all(r["runs"] == 1 and r["distance"] > 0 and r["surface_rmse"] > 0 for r in rows)
    for variants, message in (
        ('[{"sigma_one": 0.04}]', "not a set of IgefParams fields"),
        ("{not json", "not valid JSON"),
        ('[{"sigma1": -1}]', "IgefParams.sigma1"),
    ):
        bad = subprocess.run(
            [*base, "--variants", variants], capture_output=True, text=True, timeout=120
        )
        assert bad.returncode == 2 and message in bad.stderr, bad.stderr
