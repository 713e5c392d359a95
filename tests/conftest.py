"""Shared test helpers."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def run_app():
    """Run ``python ARGS...`` in the repository root; fail with its stderr on a non-zero exit."""

    def run(*args, timeout=300):
        out = subprocess.run(
            [sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout
        )
        assert out.returncode == 0, out.stderr[-3000:]
        return out.stdout

    return run


@pytest.fixture
def cylinder_side_grasp():
    """A side grasp of the ``grasp_cylinder.yaml`` cylinder, planned by the kinematic hand with
    the table (``plan_candidates``, seed 0, "open" pre-shape, P(FC) = 1): the TCP pose in the
    object frame, (4, 4), m, its rounded rotation re-orthonormalised."""
    X_OT = np.array(
        [
            [0.7064, 0.0062, 0.7078, 0.0248],
            [0.7078, -0.0076, -0.7064, 0.0106],
            [0.0011, 1.0, -0.0098, 0.0526],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )
    U, _, Vt = np.linalg.svd(X_OT[:3, :3])
    X_OT[:3, :3] = U @ Vt
    return X_OT
