"""A small parallel runner for benchmarks and dataset generation (Ray actors, JSONL results).

``run_tasks(tasks, worker, out_path, ...)`` runs every task through ``worker.run(task) -> dict``
on a pool of Ray actors and appends one JSON line per finished task to ``out_path`` as soon as
it arrives, so an interrupted run loses nothing; ``resume=True`` skips tasks whose key is
already in the file. A tqdm bar shows runs done and the ETA. A task is a dataclass of
:mod:`vhdrake.experiments.tasks` (its JSON form is ``to_dict()``; workers receive the dataclass)
or a plain JSON-serialisable dict.

Workers are given as ``"module:Class"`` plus keyword arguments: each actor imports and builds
its worker once (e.g. a Drake diagram) and reuses it for all its tasks — never fork a process
that has rendered (a forked VTK/GL context is unusable), and a MultibodyPlant cannot be
pickled. Tasks are handed out in the given order, so sort them to let actors reuse what they
built (e.g. by object).

Ray: ``address=None`` starts a local instance with ``num_workers`` CPUs that listens on
127.0.0.1 only and has no dashboard (nothing reachable from the network); ``address="auto"`` or
``"ray://host:10001"`` joins an existing cluster, so the same command scales past one machine.
``num_workers=0`` runs in-process without Ray (tests, debugging).

Recycling: a Diagram that holds Python LeafSystems is never freed in pydrake (its systems are
immortal), so a worker that builds a station per task grows by tens of MB per task.
``recycle_every=N`` replaces each Ray actor (a fresh process) after N tasks; in-process runs
do not recycle.

JSONL line: ``{"key": str, "task": {...}, "result": {...}}`` or ``{"key", "task", "error"}``,
``task`` the JSON form; :func:`read_results` returns these records as written.

Logging (``logging.getLogger(__name__)``): a failed task at WARNING (the task and its error;
the run goes on), the tasks to run and Ray's start or join at INFO. While the bar is shown, log
lines are written above it.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import logging
import os
import traceback
from pathlib import Path
from typing import Any

logger = logging.getLogger(__name__)


def task_dict(task) -> dict:
    """The JSON form of a task: ``task.to_dict()`` for a task dataclass, a dict as it is."""
    if isinstance(task, dict):
        return task
    to_dict = getattr(task, "to_dict", None)
    if to_dict is None:
        raise TypeError(f"task: expected a dict or a task with to_dict(), got {task!r}")
    return to_dict()


def task_key(task) -> str:
    """Stable identity of a task: the canonical JSON of its JSON form (:func:`task_dict`)."""
    return json.dumps(task_dict(task), sort_keys=True, separators=(",", ":"))


def load_worker(spec: str, kwargs: dict | None = None):
    """Import ``"package.module:Class"`` and build it with ``kwargs``."""
    if ":" not in spec:
        raise ValueError(f"worker: expected 'module:Class', got {spec!r}")
    module, name = spec.split(":", 1)
    cls = getattr(importlib.import_module(module), name)
    return cls(**(kwargs or {}))


def read_results(path) -> list[dict]:
    """All complete lines of a results file (a torn last line from a crash is skipped)."""
    path = Path(path)
    if not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines():
        line = line.strip()
        if not line:
            continue
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out


def _run_one(worker, task) -> dict:
    key, data = task_key(task), task_dict(task)
    try:
        return {"key": key, "task": data, "result": worker.run(task)}
    except (Exception, SystemExit) as err:  # per task (pydrake raises SystemExit for a failed
        # Drake condition, e.g. a non-finite state); the run goes on
        return {
            "key": key,
            "task": data,
            "error": f"{type(err).__name__}: {err}",
            "traceback": traceback.format_exc(limit=5),
        }


class _Actor:
    """Body of the Ray actor: builds the worker once, runs tasks on it."""

    def __init__(self, spec: str, kwargs: dict):
        os.environ.setdefault("OMP_NUM_THREADS", "1")
        self._worker = load_worker(spec, kwargs)

    def run(self, task) -> dict:
        return _run_one(self._worker, task)


def run_tasks(
    tasks: list,
    worker: str,
    out_path,
    worker_kwargs: dict | None = None,
    num_workers: int | None = None,
    address: str | None = None,
    resume: bool = False,
    desc: str = "runs",
    progress: bool = True,
    recycle_every: int | None = None,
) -> list[dict]:
    """Run ``tasks`` (task dataclasses or dicts) and return all records of ``out_path`` (old
    ones too when resuming).

    Without ``resume`` an existing ``out_path`` is replaced. Duplicated tasks run once.
    ``recycle_every``: replace a Ray actor by a fresh one after this many tasks (None: never)."""
    from tqdm import tqdm

    if recycle_every is not None and (
        isinstance(recycle_every, bool) or not isinstance(recycle_every, int) or recycle_every < 1
    ):
        raise ValueError(f"recycle_every: expected an integer ≥ 1 or None, got {recycle_every!r}")

    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    done = {r["key"] for r in read_results(out_path) if "result" in r} if resume else set()
    if not resume and out_path.exists():
        out_path.unlink()
    if resume and out_path.exists():  # drop failed or torn lines, keep finished ones
        keep = [r for r in read_results(out_path) if "result" in r]
        out_path.write_text("".join(json.dumps(r) + "\n" for r in keep))
    seen, pending = set(done), []
    for t in tasks:
        k = task_key(t)
        if k not in seen:
            seen.add(k)
            pending.append(t)
    bar = tqdm(
        total=len(pending) + len(done & {task_key(t) for t in tasks}),
        initial=len(done & {task_key(t) for t in tasks}),
        desc=desc,
        disable=not progress,
        smoothing=0.1,
    )
    if done:
        logger.info(
            "%s: %d of %d tasks done already, %d to run", desc, len(done), len(seen), len(pending)
        )
    redirect = contextlib.nullcontext()
    if progress:  # log lines above the bar, not through it
        from tqdm.contrib.logging import logging_redirect_tqdm

        redirect = logging_redirect_tqdm()
    with open(out_path, "a") as f, redirect:

        def _write(record):
            f.write(json.dumps(record) + "\n")
            f.flush()
            bar.update(1)
            if "error" in record:
                logger.warning("task failed: %s: %s", json.dumps(record["task"]), record["error"])

        if num_workers == 0:
            w = load_worker(worker, worker_kwargs) if pending else None
            for t in pending:
                _write(_run_one(w, t))
        elif pending:
            _run_ray(
                pending, worker, worker_kwargs or {}, num_workers, address, _write, recycle_every
            )
    bar.close()
    return read_results(out_path)


def in_task_order(records: list[dict], tasks: list) -> tuple[list[dict], list[dict]]:
    """The results and errors of runner ``records`` for ``tasks``, in task order (not the
    order they finished; records of other tasks are left out, a duplicated task counts once).

    Returns ``(results, errors)``: each finished task's ``result`` and, per failed task,
    ``dict(task=..., error=...)``."""
    by_key = {r["key"]: r for r in records}
    ordered = [by_key[k] for k in dict.fromkeys(task_key(t) for t in tasks) if k in by_key]
    results = [r["result"] for r in ordered if "result" in r]
    errors = [dict(task=r["task"], error=r["error"]) for r in ordered if "error" in r]
    return results, errors


LOCAL_RAY_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"  # "0": Ray's node IP is the loopback


def ray_init_kwargs(num_workers: int, address: str | None) -> dict[str, Any]:
    """``ray.init`` arguments: without ``address`` a local Ray of ``num_workers`` CPUs (0: all)
    on 127.0.0.1 without the dashboard; with ``address`` (e.g. ``"auto"`` or ``"host:6379"``),
    join that cluster. Start a local one inside :func:`loopback_only_ray`."""
    init: dict[str, Any] = dict(
        include_dashboard=False, log_to_driver=True, configure_logging=False
    )
    if address is None:
        init["num_cpus"] = num_workers or os.cpu_count() or 1
        init["_node_ip_address"] = "127.0.0.1"
    else:
        init["address"] = address
    return init


@contextlib.contextmanager
def loopback_only_ray():
    """While ``ray.init`` starts a local Ray: make its node IP the loopback, so its GCS,
    raylet, workers and agents listen on 127.0.0.1 only. (Ray 2.61 replaces a
    ``_node_ip_address`` of 127.0.0.1 by the machine's network address and its servers then
    listen on every interface; its local-only mode, meant for laptops, keeps the loopback.)"""
    import ray._private.ray_constants as constants

    saved_env, saved_flag = os.environ.get(LOCAL_RAY_ENV), constants.ENABLE_RAY_CLUSTER
    os.environ[LOCAL_RAY_ENV] = "0"  # read by Ray's child processes
    constants.ENABLE_RAY_CLUSTER = False  # read by this process (imported already)
    try:
        yield
    finally:
        constants.ENABLE_RAY_CLUSTER = saved_flag
        if saved_env is None:
            os.environ.pop(LOCAL_RAY_ENV, None)
        else:
            os.environ[LOCAL_RAY_ENV] = saved_env


def _run_ray(pending, worker, worker_kwargs, num_workers, address, write, recycle_every) -> None:
    import ray

    started = False
    if not ray.is_initialized():
        local = loopback_only_ray() if address is None else contextlib.nullcontext()
        with local:
            ray.init(**ray_init_kwargs(num_workers, address))
        started = True
    try:
        cpus = int(ray.cluster_resources().get("CPU", 1))
        if not started:
            logger.info("Ray: using the instance already running (%d CPUs)", cpus)
        elif address is None:
            logger.info("Ray: started a local instance on 127.0.0.1 (%d CPUs)", cpus)
        else:
            logger.info("Ray: joined the cluster at %s (%d CPUs)", address, cpus)
        n = max(1, min(num_workers or cpus, len(pending)))
        logger.info("Ray: %d actors of %s for %d tasks", n, worker, len(pending))
        actor_cls = ray.remote(num_cpus=1)(_Actor)
        _schedule(
            pending,
            lambda: actor_cls.remote(worker, worker_kwargs),
            n,
            write,
            recycle_every,
        )
    finally:
        if started:
            ray.shutdown()
            logger.info("Ray: shut down")


def _schedule(pending, new_actor, n: int, write, recycle_every: int | None) -> None:
    """Runs ``pending`` on ``n`` actors made by ``new_actor()``, in order, writing each record as
    it arrives. An actor that has run ``recycle_every`` tasks is killed and replaced; one that
    dies (e.g. killed for memory) fails its task with an error record and is replaced."""
    import ray
    from ray.exceptions import RayActorError

    queue = list(reversed(pending))
    slots = [[new_actor(), 0] for _ in range(n)]  # [actor, tasks run]
    running = {}  # object ref → (slot index, task)

    def submit(i):
        if queue:
            task = queue.pop()
            running[slots[i][0].run.remote(task)] = (i, task)

    for i in range(n):
        submit(i)
    while running:
        (ref,), _ = ray.wait(list(running), num_returns=1)
        i, task = running.pop(ref)
        try:
            record, died = ray.get(ref), False
        except RayActorError as err:
            record, died = {"key": task_key(task), "task": task_dict(task), "error": str(err)}, True
        write(record)
        slots[i][1] += 1
        recycle = recycle_every is not None and slots[i][1] >= recycle_every
        if died or recycle:
            ray.kill(slots[i][0])
            if queue:
                slots[i] = [new_actor(), 0]
                logger.info("Ray: actor %d %s", i, "died, replaced" if died else "recycled")
        submit(i)
