"""App helper: keep a Meshcat server alive until the user quits."""

from __future__ import annotations

import time


def serve_until_interrupted() -> None:
    """Keep an app's Meshcat server alive until Ctrl-C (apps call this after their run)."""
    print("Serving Meshcat; press Ctrl-C to quit.", flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
