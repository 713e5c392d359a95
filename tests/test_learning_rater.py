"""LearnedRater: the GraspRater protocol on an estimate, weights loading and its errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from vhdrake.grasping.candidates import GraspCandidate
from vhdrake.grasping.rating import GraspRater, best_candidates, envelope_first
from vhdrake.learning.features import FeatureParams
from vhdrake.learning.network import NetworkConfig, build_network
from vhdrake.learning.rater import LearnedRater, default_weights_path
from vhdrake.learning.training import weights_dict
from vhdrake.surface.estimate import GpisParams, estimate_surface
from vhdrake.surface.gpis import fibonacci_sphere

CENTRE = np.array([0.6, -0.1, 0.9])


def _candidate(X, tendon=(0.0, 0.0)):
    return GraspCandidate(
        X_WT=X,
        X_OT=X,
        approach_W=X[:3, 2],
        preshape="open",
        preshape_tendon=np.asarray(tendon, float),
        preshape_theta=np.zeros(14),
        theta=np.zeros(14),
        planner="surface",
        epsilon=0.1,
        force_closure=True,
        num_contacts=3,
    )


@pytest.fixture(scope="module")
def estimate():
    n = fibonacci_sphere(50)
    return estimate_surface(CENTRE + 0.05 * n, n, np.zeros((0, 3)), np.zeros((0, 3)), GpisParams())


def _rater(**kw):
    torch.manual_seed(0)
    return LearnedRater(build_network(), FeatureParams(), lattice_points=24, **kw)


def test_rates_every_candidate_on_an_estimate(estimate):
    rater = _rater()
    assert isinstance(rater, GraspRater) and rater.name == "learned"
    rng = np.random.default_rng(0)
    cands = []
    for d in fibonacci_sphere(12):
        X = np.eye(4)
        X[:3, :3] = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        X[:3, 3] = CENTRE + 0.09 * d
        cands.append(_candidate(X, rng.uniform(0, 0.3, 2)))
    scores = rater(estimate, cands)
    assert scores.shape == (12,) and np.all(np.isfinite(scores))
    assert np.all((scores >= 0) & (scores <= 1)) and len(np.unique(scores)) > 1
    assert set(rater.last_timing) == {"lattice", "features", "net"}
    assert len(best_candidates(scores)) == 12
    # one candidate rated alone gets the same score (no batch effects, eval mode)
    assert rater(estimate, cands[3:4])[0] == pytest.approx(scores[3], abs=1e-6)
    assert rater(estimate, []).shape == (0,)
    # the lattice of the last estimate is kept; another estimate gets its own
    first = rater.lattice(estimate)["lattice_potential"]
    np.testing.assert_array_equal(rater._last_lattice[1]["lattice_potential"], first)
    moved = estimate_surface(
        CENTRE + 0.01 + 0.05 * fibonacci_sphere(50),
        fibonacci_sphere(50),
        np.zeros((0, 3)),
        np.zeros((0, 3)),
        GpisParams(),
    )
    other = rater(moved, cands)
    assert rater._last_lattice[0]() is moved and not np.allclose(other, scores)


def test_the_p_fc_env_head_rates_with_its_own_column(estimate, tmp_path):
    """A two-head network: "learned" rates with the P(FC) logit, "learned_env" with the
    P(FC_env) one (here: the same weights with the two rows of the head swapped, so the
    P(FC_env) rater must give what the P(FC) rater gave before the swap)."""
    torch.manual_seed(0)
    net = build_network(NetworkConfig(outputs=("pfc", "pfc_env")))
    cands = []
    for d in fibonacci_sphere(6):
        X = np.eye(4)
        X[:3, 3] = CENTRE + 0.09 * d
        cands.append(_candidate(X))
    pfc = LearnedRater(net, FeatureParams(), lattice_points=24)
    env = LearnedRater(net, FeatureParams(), lattice_points=24, output="pfc_env")
    assert (pfc.name, env.name) == ("learned", "learned_env")
    a, b = pfc(estimate, cands), env(estimate, cands)
    assert not np.allclose(a, b)
    with torch.no_grad():
        net.head.weight.copy_(net.head.weight.flip(0))
        net.head.bias.copy_(net.head.bias.flip(0))
    np.testing.assert_allclose(env(estimate, cands), a, atol=1e-6)
    with pytest.raises(ValueError, match="predicts"):
        LearnedRater(build_network(), FeatureParams(), output="pfc_env")
    # both heads: envelope_first of the two columns
    both = LearnedRater(net, FeatureParams(), lattice_points=24, output="env_first")
    assert both.name == "learned_env_first"
    pfc_now, env_now = pfc(estimate, cands), env(estimate, cands)
    np.testing.assert_allclose(both(estimate, cands), envelope_first(pfc_now, env_now), atol=1e-6)
    with pytest.raises(ValueError, match="predicts"):
        LearnedRater(build_network(), FeatureParams(), output="env_first")
    # saved and loaded with its head
    path = tmp_path / "two.pt"
    torch.save(weights_dict(net, FeatureParams(), {"step": 1}), path)
    assert LearnedRater.load(path, output="pfc_env").model.config.outputs == ("pfc", "pfc_env")


def test_missing_or_corrupt_weights_raise_a_value_error_naming_the_path(tmp_path):
    missing = tmp_path / "none" / "grasp_metric.pt"
    with pytest.raises(ValueError, match=str(missing)):
        LearnedRater.load(missing)
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="bad.pt.*corrupt"):
        LearnedRater.load(bad)
    foreign = tmp_path / "foreign.pt"
    torch.save({"state_dict": {}}, foreign)
    with pytest.raises(ValueError, match="foreign.pt"):
        LearnedRater.load(foreign)
    good = tmp_path / "good.pt"
    torch.save(weights_dict(build_network(), FeatureParams(), {"step": 1}), good)
    rater = LearnedRater.load(good)
    assert rater.info["step"] == 1 and rater.info["path"] == str(good)
    assert default_weights_path().parts[-2:] == ("grasp_metric", "grasp_metric.pt")


def test_the_shipped_weights_load_and_rate(estimate):
    path = default_weights_path()
    assert path.is_file(), f"shipped weights missing: {path}"
    rater = LearnedRater.load()
    assert rater.info["path"] == str(path) and rater.info["step"] > 0
    X = np.eye(4)
    X[:3, 3] = CENTRE + [0.0, 0.0, 0.09]
    X[:3, :3] = np.diag([1.0, -1.0, -1.0])  # approach (z) straight down onto the sphere
    scores = rater(estimate, [_candidate(X)])
    assert scores.shape == (1,) and 0 <= scores[0] <= 1


def test_raters_by_name():
    from vhdrake.grasping.rating import EpsilonRater, RobustnessRater
    from vhdrake.learning.rater import RATER_NAMES, rater_by_name

    assert RATER_NAMES[:5] == ("epsilon", "robust", "learned", "robust_env", "learned_env")
    assert isinstance(rater_by_name("epsilon"), EpsilonRater)
    assert isinstance(rater_by_name("robust", 0.85), RobustnessRater)
    assert rater_by_name("robust_env", 0.85).label == "pfc_env"
    assert rater_by_name("robust_env_first", 0.85).label == "env_first"
    shipped = LearnedRater.load().model.config.outputs
    for name in RATER_NAMES:
        if name.startswith("learned_env") and "pfc_env" not in shipped:
            with pytest.raises(ValueError, match="predicts"):
                rater_by_name(name)
        else:
            assert rater_by_name(name, 0.85).name == name
    assert isinstance(rater_by_name("learned"), LearnedRater)  # the shipped weights
    with pytest.raises(ValueError, match="rater: expected one of epsilon, robust, learned"):
        rater_by_name("best")
