"""bench_candidates --priors: the CandidateTask field and the priors shared with bench_fusion."""

import dataclasses
import importlib.util
import inspect
import json

import pytest

from tests.conftest import ROOT
from vhdrake.experiments.runner import task_key
from vhdrake.experiments.tasks import CandidateTask
from vhdrake.station import grasp_scene
from vhdrake.station.grasp_scene import PRIORS_RADIUS_MIN, free_space_evidence, prior_gpis
from vhdrake.surface.estimate import GpisParams

BASE = dict(object="box", orientation=0, seed=0, num_candidates=5, n_samples=4)


def _app(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "apps" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_candidate_task_priors_round_trips_and_default_keeps_old_keys():
    task = CandidateTask(**BASE, priors=True)
    assert task.to_dict()["priors"] is True
    assert CandidateTask.from_dict(task.to_dict()) == task
    plain = CandidateTask(**BASE)
    assert "priors" not in plain.to_dict()  # existing JSONL records keep their keys
    assert task_key(plain) == task_key(CandidateTask.from_dict(dict(BASE)))
    assert task_key(plain) != task_key(task)
    with pytest.raises(ValueError, match="priors"):
        CandidateTask(**BASE, priors="yes")


def test_prior_gpis_is_what_bench_fusion_priors_uses(tmp_path, monkeypatch):
    fusion = _app("bench_fusion")
    seen = {}

    def fake_run_object(name, params, max_touches, support_plane, strategy, args=None):
        seen.update(params=params, support_plane=support_plane, args=args)
        return dict(object=name, rmse_mm={}, contacts=[])

    monkeypatch.setattr(fusion, "run_object", fake_run_object)
    fusion.main(["--objects", "box", "--priors", "--json", str(tmp_path / "f.json")])
    table_z = 0.85
    assert seen["support_plane"] and seen["args"].free_space  # run_object adds support_z
    used = dataclasses.replace(seen["params"], support_z=table_z)
    assert used == prior_gpis(table_z=table_z)
    assert used.support_contacts and used.radius_min == PRIORS_RADIUS_MIN
    assert prior_gpis(GpisParams(), table_z) == used  # what the candidate worker builds
    # bench_fusion's free-space options default to the shared function's defaults.
    args = seen["args"]
    defaults = {k: p.default for k, p in inspect.signature(free_space_evidence).parameters.items()}
    for opt in ("stride", "voxel", "scale", "ball", "cap"):
        assert getattr(args, f"free_{opt}") == defaults[opt], opt
    assert not args.s2_view  # the chosen set gives S2 no DepthView (nor does sense_scene)


def test_free_space_evidence_without_a_view_is_empty():
    assert free_space_evidence(None, [[0.0, 0.0, 0.9]], 0.85) == {}
    assert prior_gpis(GpisParams(support_z=0.7)).support_z == 0.7
    assert "priors" in inspect.signature(grasp_scene.sense_scene).parameters


def test_bench_fusion_priors_include_symmetry_and_the_sensing_pose(tmp_path, monkeypatch):
    fusion = _app("bench_fusion")
    seen = []
    monkeypatch.setattr(
        fusion,
        "run_object",
        lambda name, params, touches, plane, strategy, args: (
            seen.append(args) or dict(object=name, rmse_mm={})
        ),
    )
    out = tmp_path / "f.json"
    fusion.main(["--objects", "box", "--priors", "--json", str(out)])
    fusion.main(
        ["--objects", "box", "--priors", "--no_symmetry", "--torso", "-0.3", "--json", str(out)]
    )
    assert seen[0].symmetry and not seen[1].symmetry
    assert fusion.sensing_joints(seen[0]) == grasp_scene.SENSING_JOINTS
    assert fusion.sensing_joints(seen[1]) == {"TorsoJoint": -0.3}
    assert json.loads(out.read_text())["sensing_joints"] == {"TorsoJoint": -0.3}
    with pytest.raises(SystemExit):
        fusion.main(["--objects", "box", "--torso", "0.2", "--json", str(out)])
