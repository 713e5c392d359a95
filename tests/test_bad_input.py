"""Bad input, every entry point: each app refuses it at argument or input checking, within
seconds, with exit code 2 (usage) or 1 (runtime), one error line naming the input, and no
traceback; the public loaders raise ``ValueError`` (or ``FileNotFoundError``) naming it.

The table runs each case as a subprocess, as a user would type it. ``{tmp}`` is a folder with
bad files (see :func:`bad_files`; ``{tmp}/resume`` holds interrupted runs of another config),
``{busy}`` a port something already listens on, ``{run}`` a folder with a small dataset and a
training run of one step (:func:`training_run`, built only for the cases that use it).
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

ROOT = Path(__file__).resolve().parents[1]
CASE_TIMEOUT = 45  # s: a bad input must fail at checking, long before the run

# (id, app and arguments, exit code, text the error line must contain)
CASES = [
    # unknown object names and mesh files
    ("unknown_object", "gpis_demo.py --object no_such_thing", 2, "no_such_thing"),
    ("unknown_object_plan", "plan_grasps.py --object no_such_thing", 2, "no_such_thing"),
    ("unknown_object_explore", "explore.py --loop_once --object no_such_thing", 2, "no_such"),
    ("unknown_object_grasp", "grasp.py --loop_once --object no_such_thing", 2, "no_such_thing"),
    (
        "unknown_bench_object",
        "bench_fusion.py --objects nothing_here --json {tmp}/o.json",
        2,
        "nothing_here",
    ),
    ("missing_mesh", "gpis_demo.py --object {tmp}/missing.obj", 2, "missing.obj"),
    ("missing_mesh_explore", "explore.py --loop_once --object {tmp}/gone.stl", 2, "gone.stl"),
    ("corrupt_obj", "gpis_demo.py --object {tmp}/corrupt.obj", 2, "corrupt.obj"),
    ("empty_obj", "gpis_demo.py --object {tmp}/empty.obj", 2, "empty.obj"),
    ("binary_junk_stl", "gpis_demo.py --object {tmp}/junk.stl", 2, "junk.stl"),
    ("flat_open_mesh", "gpis_demo.py --object {tmp}/flat.obj", 2, "flat.obj"),
    ("mesh_in_millimetres", "gpis_demo.py --object {tmp}/mm_box.stl", 2, "90 m across"),
    ("unsupported_format", "gpis_demo.py --object {tmp}/model.step", 2, "model.step"),
    # scenarios
    ("missing_scenario", "view_station.py --scenario_file {tmp}/none.yaml", 2, "none.yaml"),
    ("scenario_typo_field", "view_station.py --scenario_file {tmp}/typo.yaml", 2, "objekt"),
    ("scenario_text_typo", "explore_station.py --scenario_text '{{tabel: {{}}}}'", 2, "tabel"),
    (
        "scenario_wrong_type",
        "view_station.py --scenario_text 'table: {{top_height: high}}'",
        2,
        "high",
    ),
    (
        "scenario_negative_step",
        "explore_station.py --scenario_text 'plant_config: {{time_step: -0.001}}'",
        2,
        "time_step",
    ),
    ("scenario_bad_yaml", "view_station.py --scenario_text 'table: [unclosed'", 2, "scenario text"),
    (
        "scenario_list_field_wrong_type",
        "view_station.py --scenario_text 'table: {{size: 0.6}}'",
        2,
        "table.size",
    ),
    (
        "scenario_list_entry_wrong_type",
        "view_station.py --scenario_text 'object: {{xy: [0.6, left]}}'",
        2,
        "object.xy",
    ),
    # wrong types, negative, zero and NaN numbers
    ("resolution_zero", "gpis_demo.py --resolution 0", 2, "--resolution"),
    ("contacts_negative", "gpis_demo.py --contacts -3", 2, "--contacts"),
    ("touch_period_nan", "gpis_demo.py --touch_period nan", 2, "--touch_period"),
    ("noise_negative", "gpis_demo.py --position_noise -0.01", 2, "--position_noise"),
    ("seed_not_a_number", "gpis_demo.py --seed abc", 2, "--seed"),
    ("realtime_rate_nan", "explore.py --realtime_rate nan", 2, "--realtime_rate"),
    ("max_contacts_negative", "explore.py --max_contacts -3", 2, "--max_contacts"),
    ("touches_negative", "explore_station.py --touches -1", 2, "--touches"),
    ("max_time_zero", "explore_station.py --max_time 0", 2, "--max_time"),
    ("duration_negative", "view_station.py --duration -5", 2, "--duration"),
    ("duration_nan", "view_station.py --duration nan", 2, "--duration"),
    ("yaw_nan", "plan_grasps.py --yaw nan", 2, "--yaw"),
    ("yaw_inf", "plan_grasps.py --yaw inf", 2, "--yaw"),
    ("num_candidates_zero", "plan_grasps.py --num_candidates 0", 2, "--num_candidates"),
    ("n_samples_negative", "plan_grasps.py --n_samples -1", 2, "--n_samples"),
    ("grasp_max_time_nan", "grasp.py --max_time nan", 2, "--max_time"),
    (
        "bench_resolution_zero",
        "bench_reconstruction.py --resolution 0 --json {tmp}/r.json",
        2,
        "--resolution",
    ),
    (
        "bench_contacts_negative",
        "bench_reconstruction.py --contacts -3 --json {tmp}/r.json",
        2,
        "--contacts",
    ),
    (
        "bench_points_zero",
        "bench_fusion_scaling.py --points 100 0 --json {tmp}/s.json",
        2,
        "--points",
    ),
    ("tune_seeds_zero", "tune_exploration.py --seeds 0 --json {tmp}/t.json", 2, "--seeds"),
    ("bench_runs_negative", "bench_exploration.py --runs -1 --json {tmp}/e.json", 2, "--runs"),
    (
        "bench_workers_negative",
        "bench_candidates.py --workers -2 --json {tmp}/c.json",
        2,
        "--workers",
    ),
    (
        "generate_recycle_zero",
        "generate_grasp_data.py --out {tmp}/gen_recycle --quick --recycle_every 0",
        2,
        "--recycle_every",
    ),
    (
        "bench_planner_params_value",
        'bench_candidates.py --json {tmp}/c.json --planner_params \'{{"robust_label":"lift"}}\'',
        2,
        "--planner_params: robust_label: expected one of",
    ),
    # ports and output files
    ("port_in_use", "gpis_demo.py --loop_once --meshcat_port {busy}", 1, "{busy}"),
    ("port_out_of_range", "view_station.py --meshcat_port 99999", 2, "--meshcat_port"),
    ("record_wrong_suffix", "gpis_demo.py --record {tmp}/run.txt", 2, "--record"),
    ("record_missing_dir", "view_station.py --record {tmp}/no/such/dir/run.html", 2, "--record"),
    ("json_unwritable_explore", "explore.py --json /proc/vhdrake.json", 2, "--json"),
    ("json_unwritable_station", "explore_station.py --json /proc/vhdrake.json", 2, "--json"),
    ("json_unwritable_bench", "bench_gpis.py --quick --json /proc/vhdrake.json", 2, "--json"),
    ("json_unwritable_perception", "bench_perception.py --quick --json /proc/v.json", 2, "--json"),
    ("json_is_a_directory", "bench_station.py --quick --json {tmp}", 2, "--json"),
    ("json_under_a_file", "bench_reconstruction.py --json {tmp}/empty.obj/r.json", 2, "empty.obj"),
    # an interrupted benchmark resumed with another config: refused before any run, naming
    # what differs (the runs on file were made with the values "there")
    (
        "resume_other_candidates",
        "bench_candidates.py --json {tmp}/resume/c.json --objects 013_apple --quick --workers 0"
        " --resume",
        2,
        "num_candidates: 12 there, 200 here",
    ),
    (
        "resume_other_exploration_settings",
        "bench_exploration.py --json {tmp}/resume/e.json --objects sphere --runs 1"
        " --strategies igef --workers 0 --resume",
        2,
        'collision: "convex_hull" there, "coacd" here',
    ),
    (
        "resume_other_tuning_variant",
        "tune_exploration.py --json {tmp}/resume/t.json --objects sphere --seeds 1 --workers 0"
        " --resume",
        2,
        "igef:",
    ),
    (
        "resume_other_dataset_config",
        "generate_grasp_data.py --out {tmp}/resume/data --quick --num_candidates 30 --resume",
        2,
        "num_candidates: 20 there, 30 here",
    ),
    (
        "resume_other_training_config",
        "train_grasp_metric.py --data {run}/data --out {run}/run --val_fraction 0.25"
        " --batch_size 32 --no_progress --resume",
        1,
        "batch_size",
    ),
]

# Cases that need a change in a file this table's author does not own; strict, so the mark
# must go once the change is in.
PENDING: dict[str, str] = {}  # case id -> why it is expected to fail (strict xfail)


def _params(cases):
    return [
        pytest.param(c, id=c[0], marks=pytest.mark.xfail(strict=True, reason=PENDING[c[0]]))
        if c[0] in PENDING
        else pytest.param(c, id=c[0])
        for c in cases
    ]


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory) -> Path:
    """A folder of bad inputs: unreadable, empty, flat, millimetre-sized meshes and scenarios."""
    tmp = tmp_path_factory.mktemp("bad_input")
    (tmp / "corrupt.obj").write_text("v 0 0 0\nv 1 0 0\nf 1 2 9\n")  # a face past the vertices
    (tmp / "empty.obj").write_text("")
    (tmp / "junk.stl").write_bytes(b"\x00\x01garbage" * 10)
    (tmp / "model.step").write_text("ISO-10303-21;\n")
    flat = trimesh.Trimesh(
        [[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0.1, 0.1, 0]], [[0, 1, 2], [1, 3, 2]]
    )
    flat.export(tmp / "flat.obj")  # one open square: not watertight, no volume
    trimesh.creation.box([90.0, 50.0, 30.0]).export(tmp / "mm_box.stl")  # mm read as m
    (tmp / "typo.yaml").write_text("objekt:\n  name: box\n")
    _interrupted_runs(tmp / "resume")
    return tmp


def _finished(path: Path, task, settings: dict | None = None) -> None:
    """A results file of ``vhdrake.experiments.runner`` with one finished ``task``."""
    from vhdrake.experiments.runner import task_key

    path.write_text(json.dumps({"key": task_key(task), "task": task.to_dict(), "result": {}}))
    if settings is not None:
        path.with_name(path.name + ".settings.json").write_text(json.dumps(settings))


def _interrupted_runs(folder: Path) -> None:
    """Runs interrupted with one config, for the cases that resume them with another: a
    baseline scene of 12 candidates, an exploration on convex hulls, a tuning variant, and a
    grasp-data manifest of 20 candidates per scene (nothing else of it is needed to refuse)."""
    from vhdrake.experiments import grasp_data_store as store
    from vhdrake.experiments.tasks import CandidateTask, ExplorationTask

    folder.mkdir()
    cand = CandidateTask(object="013_apple", orientation=0, seed=0, num_candidates=12, n_samples=16)
    _finished(folder / "c.jsonl", cand)
    explore = ExplorationTask(object="sphere", strategy="igef", seed=0)
    gpis = {"gpis_radius_min": None, "gpis_radius_factor": None}
    _finished(folder / "e.runs.jsonl", explore, {"collision": "convex_hull", **gpis})
    variant = ExplorationTask(object="sphere", strategy="igef", seed=0, igef={"sigma1": 0.05})
    _finished(folder / "t.runs.jsonl", variant, gpis)
    sys.path.insert(0, str(ROOT / "apps"))
    try:
        import generate_grasp_data as gen
    finally:
        sys.path.remove(str(ROOT / "apps"))
    parser = gen._parser()
    args = parser.parse_args(["--out", str(folder / "data"), "--quick", "--num_candidates", "20"])
    manifest = gen._manifest(gen._config(args, parser), 4, {}, "running")
    store.write_json_atomic(folder / "data" / store.MANIFEST, manifest)


@pytest.fixture(scope="module")
def training_run(tmp_path_factory) -> Path:
    """A small synthetic dataset (``data/``) and a training run of one step (``run/``, its
    checkpoint made with the default batch size 64)."""
    from test_learning_dataset import make_synthetic_dataset

    root = tmp_path_factory.mktemp("training_run")
    make_synthetic_dataset(root / "data", n_scenes=4, n_cand=40)
    cmd = ["apps/train_grasp_metric.py", "--data", str(root / "data"), "--out", str(root / "run")]
    cmd += ["--max_steps", "1", "--val_fraction", "0.25", "--val_subset", "16", "--no_progress"]
    done = subprocess.run([sys.executable, *cmd], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-3000:]
    return root


@pytest.fixture(scope="module")
def busy_port():
    """A port on 127.0.0.1 that something already listens on."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        yield s.getsockname()[1]


def _error_line(stderr: str) -> str:
    """The one line that says what went wrong (argparse prints usage before it)."""
    lines = [line for line in stderr.splitlines() if "error:" in line]
    assert len(lines) == 1, f"expected one error line, got:\n{stderr[-3000:]}"
    return lines[0]


@pytest.mark.parametrize("case", _params(CASES))
def test_app_refuses_bad_input(case, bad_files, busy_port, request):
    _, command, code, needle = case
    fill = {"tmp": str(bad_files), "busy": str(busy_port)}
    if "{run}" in command:
        fill["run"] = str(request.getfixturevalue("training_run"))
    import shlex

    app, *args = [part.format(**fill) for part in shlex.split(command)]
    done = subprocess.run(
        [sys.executable, f"apps/{app}", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=CASE_TIMEOUT,
    )
    assert "Traceback" not in done.stderr, done.stderr[-3000:]
    assert done.returncode == code, (done.returncode, done.stderr[-2000:])
    line = _error_line(done.stderr)
    assert needle.format(**fill) in line, line


def test_the_table_is_big_enough():
    assert len(CASES) >= 30
    apps = {c[1].split()[0] for c in CASES}
    meshcat_apps = {"gpis_demo.py", "explore.py", "explore_station.py", "plan_grasps.py"}
    assert meshcat_apps | {"view_station.py", "grasp.py"} <= apps


def test_debug_shows_the_traceback(busy_port):
    """``--debug`` turns the one line back into the traceback (for bug reports)."""
    done = subprocess.run(
        [sys.executable, "apps/gpis_demo.py", "--loop_once", "--meshcat_port", str(busy_port)]
        + ["--debug"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=CASE_TIMEOUT,
    )
    assert done.returncode == 1 and "Traceback" in done.stderr and "ValueError" in done.stderr


# The public loaders, in-process: ValueError (or FileNotFoundError) naming the input.
LOADER_CASES = [
    ("corrupt.obj", ValueError, "corrupt.obj"),
    ("empty.obj", ValueError, "empty.obj"),
    ("junk.stl", ValueError, "junk.stl"),
    ("flat.obj", ValueError, "encloses no volume"),
    ("mm_box.stl", ValueError, "millimetres"),
    ("model.step", ValueError, "model.step"),
    ("missing.ply", FileNotFoundError, "missing.ply"),
]


@pytest.mark.parametrize("name, error, needle", LOADER_CASES, ids=[c[0] for c in LOADER_CASES])
def test_object_loader_names_the_bad_file(bad_files, name, error, needle):
    from vhdrake import objects

    with pytest.raises(error, match=needle.replace(".", r"\.")):
        objects.load(bad_files / name, collision="convex_hull")


def test_a_mesh_in_millimetres_reads_fine_scaled_to_metres(bad_files):
    """The refusal's advice works: the same file at scale 0.001 is a 9 cm box."""
    from vhdrake import objects

    obj = objects.load(bad_files / "mm_box.stl", scale=0.001, collision="convex_hull")
    assert np.allclose(sorted(obj.mesh.extents), [0.03, 0.05, 0.09])


@pytest.mark.parametrize(
    "text, needle",
    [
        ("objekt: {name: box}", "objekt"),
        ("table: {top_height: high}", "high"),
        ("[1, 2", "scenario"),
    ],
)
def test_scenario_loader_names_the_bad_field(text, needle):
    from vhdrake.station import load_scenario

    with pytest.raises(ValueError, match=needle):
        load_scenario(None, text)


# The shared validators (vhdrake.core.cli), in-process.
@pytest.mark.parametrize(
    "validator, text",
    [
        ("positive_int", "0"),
        ("positive_int", "1.5"),
        ("nonnegative_int", "-1"),
        ("positive_float", "nan"),
        ("positive_float", "-inf"),
        ("nonnegative_float", "inf"),
        ("finite_float", "nan"),
        ("positive_duration", "-5"),
        ("port", "0"),
    ],
)
def test_cli_validators_refuse(validator, text):
    import argparse

    from vhdrake.core import cli

    with pytest.raises(argparse.ArgumentTypeError, match=f"expected .*got '{text}'"):
        getattr(cli, validator)(text)


def test_cli_validators_accept_good_values(tmp_path):
    import argparse

    from vhdrake.core import cli

    assert cli.positive_int("3") == 3 and cli.nonnegative_int("0") == 0
    assert cli.nonnegative_float("0") == 0.0 and cli.positive_duration("inf") == float("inf")
    assert cli.int_in_range(4, 256)("4") == 4 and cli.port("7000") == 7000
    assert cli.float_between(0.0, 90.0)("10") == 10.0
    for text in ("0", "90", "nan", "x"):
        with pytest.raises(argparse.ArgumentTypeError, match=f"expected a number in .*'{text}'"):
            cli.float_between(0.0, 90.0)(text)
    assert cli.output_file(".json")(str(tmp_path / "a.json")) == tmp_path / "a.json"
    assert cli.output_file(make_parents=True)(str(tmp_path / "new" / "dir" / "a.json"))


def test_write_text_atomic_leaves_no_half_file(tmp_path):
    from vhdrake.core import cli

    path = tmp_path / "out.json"
    cli.write_text_atomic(path, "old\n")

    with pytest.raises(TypeError):
        cli.write_text_atomic(path, object())  # the write fails half-way
    assert path.read_text() == "old\n" and [p.name for p in tmp_path.iterdir()] == ["out.json"]


def test_resume_mismatch_names_what_differs():
    """Resuming the same tasks, or more of them, is fine; other values are named."""
    from vhdrake.core import cli

    old = [{"object": "box", "seed": 0, "num_candidates": 12}]
    assert cli.resume_mismatch(old, old) is None
    assert (
        cli.resume_mismatch(old, old + [{"object": "cup", "seed": 0, "num_candidates": 12}]) is None
    )
    new = [{"object": "box", "seed": s, "num_candidates": 200} for s in range(2)]
    assert cli.resume_mismatch(old, new) == "num_candidates: 12 there, 200 here"
    assert cli.resume_mismatch([], new) is None
