"""The grasp-rating protocol: the ε baseline and the ranking of candidates."""

import numpy as np
import pytest

from vhdrake.grasping.candidates import GraspCandidate
from vhdrake.grasping.rating import EpsilonRater, GraspRater, best_candidates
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
