"""App helpers: start Meshcat on this machine only, keep it alive until the user quits."""

from __future__ import annotations

import time

from pydrake.geometry import Meshcat, MeshcatParams


def start_meshcat(host: str = "localhost") -> Meshcat:
    """A Meshcat server bound to ``host`` (default: this machine only; Drake's own default,
    ``"*"``, listens on every network interface). Apps call this instead of ``StartMeshcat``;
    on a remote machine, forward the port (``ssh -L 7000:localhost:7000 host``)."""
    return Meshcat(MeshcatParams(host=host))


def serve_until_interrupted() -> None:
    """Keep an app's Meshcat server alive until Ctrl-C (apps call this after their run)."""
    print("Serving Meshcat; press Ctrl-C to quit.", flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
