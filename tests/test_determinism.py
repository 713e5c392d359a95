"""Determinism of the benchmark apps: the same command twice gives the same JSON.

Each benchmark in ``apps/bench_*.py`` runs twice in its smallest configuration with the same seed
(``--workers 0``: in-process), each run in a folder of its own, and the two summaries must be
equal after dropping what measures the machine rather than the method: wall-clock timings
(keys with a token ``s``, ``ms``, ``seconds``, ``wall``, ``elapsed``, ``time``, ``rtf`` or
``speedup``, e.g. ``wall_s``, ``fit_s``, ``labels_per_s_per_core``, ``time_ratio_…``),
the machine (``machine``, load averages, platform, host names, timestamps) and the few
per-app values derived from timings (:data:`TIMING_DERIVED`). Paths that name the run's
folder are compared with that folder replaced by ``<out>``.

Same command, same process layout: the comparison is **exact** (``==`` on every number).

Apps with ``--workers`` also run once with ``--workers 2`` (Ray actors, two tasks so both
actors work) and that summary must equal the in-process one, ``workers`` aside. Floats are
compared there with a relative tolerance of 1e-9 (absolute 1e-12), because a Ray actor may
run its linear algebra with another thread count than the test's process, and a different
reduction order changes the last bits of a sum (float addition is not associative); counts,
labels and strings must still be equal. (On the development machine the results are in fact
bit-identical.)

Together the runs take about 3 minutes of one core; ``make test`` spreads them over its
workers.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RUN_TIMEOUT = 300  # s per run; the smallest configurations take 2–25 s on 2 cores

# app: the smallest configuration, and whether it has --workers (then it has two tasks)
BENCHMARKS = {
    "bench_candidates": (
        "--quick --objects 013_apple --orientations 2 --num_candidates 12 --n_samples 4",
        True,
    ),
    "bench_execution": (  # one whole S1–S6 run of the grasp cylinder without a touch
        "--objects cylinder --placements 1 --attempts 1 --touches 0 --num_candidates 50 "
        "--max_time 20 --workers 0",
        False,
    ),
    "bench_exploration": ("--objects sphere --runs 2 --strategies igef", True),
    "bench_footprint": (
        "--objects 061_foam_brick --placements 1 --reach 0.08 --depth 0.01 0.02 --preshape open "
        "--no_progress",
        True,
    ),
    "bench_fusion": ("--objects 057_racquetball --max_touches 1", False),
    "bench_fusion_scaling": ("--quick --objects box --points 100 300 --max_visual 150", False),
    "bench_gpis": ("--quick --no_gpytorch --seed 0", False),
    "bench_label_validity": (
        "--objects spray_bottle --placements 1 --per_placement 2 --no_progress",
        True,
    ),
    "bench_grasp_metric": (
        "--objects 013_apple --orientations 2 --num_candidates 12 --max_touches 0 --no_progress",
        True,
    ),
    "bench_perception": ("--quick", False),
    "bench_reach": ("--objects multimeter --poses 1 --settle 2 --no_progress", True),
    "bench_reconstruction": ("--quick --seed 0", False),
    "bench_station": ("--quick", False),
}

VOLATILE_TOKENS = {
    "s", "ms", "seconds", "wall", "elapsed", "time", "rtf", "speedup",
    "machine", "load", "platform", "hostname", "host", "node", "pid",
    "timestamp", "date", "updated", "started", "finished",
}  # fmt: skip
KEEP = {"time_step"}  # configuration, not a measurement
TIMING_DERIVED = {
    "bench_gpis": {"mean_grad_over_exp", "variance_over_exp"},  # time ratios
    "bench_station": {"meets_goal"},  # real-time factor ≥ its goal
}


def _volatile(key: str, app: str) -> bool:
    if key in KEEP:
        return False
    tokens = set(re.split(r"[_@/\-. ]+", key.lower()))
    return bool(tokens & VOLATILE_TOKENS) or key in TIMING_DERIVED.get(app, ())


def stable(value, app: str, out: Path, drop: frozenset = frozenset()):
    """``value`` (parsed JSON) without its volatile keys, ``out`` in strings as ``<out>``."""
    if isinstance(value, dict):
        return {
            k: stable(v, app, out, drop)
            for k, v in value.items()
            if not _volatile(k, app) and k not in drop
        }
    if isinstance(value, list):
        return [stable(v, app, out, drop) for v in value]
    if isinstance(value, str):
        return value.replace(str(out), "<out>")
    return value


def differences(a, b, rel: float = 0.0, abs_: float = 0.0, path: str = "") -> list[str]:
    """Where ``a`` and ``b`` differ (JSON paths), floats within ``rel``/``abs_``."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{path}/{k}: only in one run" for k in sorted(set(a) ^ set(b))]
        for k in sorted(set(a) & set(b)):
            out += differences(a[k], b[k], rel, abs_, f"{path}/{k}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: {len(a)} vs {len(b)} entries"]
        pairs = enumerate(zip(a, b, strict=True))
        return [d for i, (x, y) in pairs for d in differences(x, y, rel, abs_, f"{path}[{i}]")]
    both_float = isinstance(a, float) and isinstance(b, float)
    if both_float and (rel or abs_) and math.isclose(a, b, rel_tol=rel, abs_tol=abs_):
        return []
    if a != b and not (both_float and math.isnan(a) and math.isnan(b)):
        return [f"{path}: {a!r} vs {b!r}"]
    return []


def run(app: str, args: str, out: Path, workers: int | None) -> dict:
    """Run ``app`` with ``args`` (and ``--workers``) writing ``out/summary.json``."""
    out.mkdir(parents=True)
    cmd = [sys.executable, str(ROOT / "apps" / f"{app}.py"), *args.split()]
    cmd += ["--json", str(out / "summary.json")]
    if workers is not None:
        cmd += ["--workers", str(workers)]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert done.returncode == 0, f"{' '.join(cmd)}\n{done.stderr[-3000:]}"
    return json.loads((out / "summary.json").read_text())


def test_every_benchmark_is_covered():
    apps = {p.stem for p in (ROOT / "apps").glob("bench_*.py")}
    assert apps == set(BENCHMARKS), sorted(apps ^ set(BENCHMARKS))


def test_volatile_keys():
    timings = ("wall_s", "fit_s", "labels_per_s_per_core", "time_ratio_drake_over_numpy")
    for key in (*timings, "rtf_with_camera", "camera_ms_per_frame", "machine", "load_average", "s"):
        assert _volatile(key, "any"), key
    for key in ("rmse_mm", "time_step", "num_candidates", "success_rate", "seed", "scenes"):
        assert not _volatile(key, "any"), key
    assert differences({"a": [1.0, 2.0]}, {"a": [1.0, 2.0 + 1e-12]}, rel=1e-9) == []
    assert differences({"a": [1.0, 2.0]}, {"a": [1.0, 2.1]}, rel=1e-9) == ["/a[1]: 2.0 vs 2.1"]


@pytest.mark.parametrize("app", sorted(BENCHMARKS))
def test_same_seed_same_summary(app, tmp_path):
    args, has_workers = BENCHMARKS[app]
    workers = 0 if has_workers else None
    first = run(app, args, tmp_path / "a", workers)
    second = run(app, args, tmp_path / "b", workers)
    a = stable(first, app, tmp_path / "a")
    b = stable(second, app, tmp_path / "b")
    assert a, "nothing left to compare"
    diff = differences(a, b)
    assert not diff, f"{app} differs between two identical runs:\n" + "\n".join(diff[:20])
    if has_workers:
        ray = run(app, args, tmp_path / "c", 2)
        drop = frozenset({"workers"})
        a = stable(first, app, tmp_path / "a", drop)
        c = stable(ray, app, tmp_path / "c", drop)
        diff = differences(a, c, rel=1e-9, abs_=1e-12)
        assert not diff, f"{app}: --workers 2 differs from 0:\n" + "\n".join(diff[:20])
