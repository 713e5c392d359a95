"""bench_fusion on a user's mesh file with the scene priors, and the fusion scaling benchmark."""

import json

import trimesh


def test_bench_fusion_takes_a_mesh_file_and_the_priors(tmp_path, run_app):
    mesh = tmp_path / "my_box.obj"
    trimesh.creation.box((0.06, 0.08, 0.05)).export(mesh)
    out = tmp_path / "fusion.json"
    run_app(
        "apps/bench_fusion.py",
        "--objects",
        str(mesh),
        "--max_touches",
        "0",
        "--support_plane",
        "--support_contacts",
        "--free_space",
        "--json",
        str(out),
    )
    result = json.loads(out.read_text())
    row = result["rows"][0]
    assert result["free_space"] and result["gpis"]["support_contacts"]
    assert row["perception_status"] == "ok" and row["free_points"] > 20
    assert row["rmse_mm"]["0"] < 10.0  # a box seen from one view, completed by the priors


def test_bench_fusion_rejects_an_unknown_object(tmp_path):
    import subprocess
    import sys

    from tests.conftest import ROOT

    done = subprocess.run(
        [sys.executable, "apps/bench_fusion.py", "--objects", "no_such_thing", "--json", "x.json"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert done.returncode != 0 and "--objects" in done.stderr


def test_bench_fusion_scaling_quick(tmp_path, run_app):
    out = tmp_path / "scaling.json"
    run_app(
        "apps/bench_fusion_scaling.py",
        "--quick",
        "--objects",
        "box",
        "--points",
        "100",
        "300",
        "--max_visual",
        "150",
        "--json",
        str(out),
    )
    result = json.loads(out.read_text())
    assert {r["method"] for r in result["rows"]} == {"exact", "voxel"}
    voxel = [r for r in result["rows"] if r["method"] == "voxel" and r["target_points"] == 300]
    assert voxel[0]["gpis_points"] <= 150 and voxel[0]["rmse_mm"] < 10.0


def test_bench_fusion_rejects_bad_numbers_before_any_scene(tmp_path):
    import subprocess
    import sys

    from tests.conftest import ROOT

    for flag, value in [("--max_touches", "-2"), ("--radius_min", "nan"), ("--free_scale", "-1")]:
        done = subprocess.run(
            [sys.executable, "apps/bench_fusion.py", flag, value, "--json", str(tmp_path / "x")],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert done.returncode == 2 and f"{flag}: expected" in done.stderr
        assert "Traceback" not in done.stderr and not (tmp_path / "x").exists()
