"""The grasp-rating protocol: the ε baseline and the ranking of candidates."""

import numpy as np
import pytest

from vhdrake.grasping.candidates import GraspCandidate
from vhdrake.grasping.rating import (
    ENV_FIRST_THRESHOLD,
    EpsilonRater,
    GraspRater,
    best_candidates,
    envelope_first,
    label_of,
)
from vhdrake.surface.estimate import GpisEstimate


def candidate(epsilon: float) -> GraspCandidate:
    X = np.eye(4)
    return GraspCandidate(
        X_WT=X,
        X_OT=X,
        approach_W=X[:3, 2],
        preshape="open",
        preshape_tendon=np.zeros(2),
        preshape_theta=np.zeros(14),
        theta=np.zeros(14),
        planner="surface",
        epsilon=epsilon,
        force_closure=epsilon > 0,
        num_contacts=3,
    )


def test_epsilon_rater_is_a_grasp_rater_and_scores_the_planners_epsilon():
    rater = EpsilonRater()
    assert isinstance(rater, GraspRater) and rater.name == "epsilon"
    scores = rater(GpisEstimate(), [candidate(0.0), candidate(0.12), candidate(0.05)])
    np.testing.assert_array_equal(scores, [0.0, 0.12, 0.05])
    assert rater(GpisEstimate(), []).shape == (0,)


def test_best_candidates_orders_by_score_and_keeps_ties_in_planning_order():
    np.testing.assert_array_equal(best_candidates([0.1, 0.3, 0.1, 0.2]), [1, 3, 0, 2])
    np.testing.assert_array_equal(best_candidates([0.1, 0.3, 0.1, 0.2], k=2), [1, 3])
    with pytest.raises(ValueError, match="scores: expected finite values.*\\[1\\]"):
        best_candidates([0.1, np.nan])


def test_envelope_first_ranks_likely_enveloping_grasps_first_then_by_p_fc():
    pfc = np.array([1.0, 0.2, 0.95, 0.5, 0.0])
    env = np.array([0.0, 0.91, ENV_FIRST_THRESHOLD, 0.89, 0.0])
    scores = envelope_first(pfc, env)
    # P(FC_env) ≥ 0.9 first (by P(FC_env)), then the rest by P(FC); the 0.89 does not count
    assert list(best_candidates(scores)) == [1, 2, 0, 3, 4]
    np.testing.assert_allclose(scores, [1.0, 1.91, 1.9, 0.5, 0.0])
    assert list(best_candidates(envelope_first(pfc, env, threshold=0.85))) == [1, 2, 3, 0, 4]
    with pytest.raises(ValueError, match="pfc_env: expected"):
        envelope_first(pfc, env[:3])
    with pytest.raises(ValueError, match="threshold"):
        envelope_first(pfc, env, threshold=0.0)


def test_label_of_parses_a_rater_name_of_one_family():
    assert label_of("robust", "robust") == "pfc"
    assert label_of("oracle_env", "oracle") == "pfc_env"
    assert label_of("learned_env_first", "learned") == "env_first"
    assert label_of("learned_env", "robust") is None and label_of("epsilon", "oracle") is None
