"""Shared test helpers."""

import subprocess
import sys
from pathlib import Path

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
