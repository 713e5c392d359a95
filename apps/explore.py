"""Next-best-touch tactile exploration of one object, live in Meshcat (thesis §3.1, §3.6.1).

A free fingertip explores an object with the RND, GP-V or IGEF strategy until 80 % of its
surface lies within 2 cm of a touch (or 10 touches add nothing). Colours follow Table 3.4:
contacts are small blue boxes with normal lines, the travelled path a blue curve, the GPIS
estimate grey, the object yellow, and the last rated candidates red (low) to green (high).
"""

from __future__ import annotations

import argparse
import json

from vhdrake import exploration as ex
from vhdrake.experiments.exploration_sim import ExplorationSim, ExplorationSimParams
from vhdrake.station.fingertip_exploration import FingertipExplorationParams


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--object", default="sphere", help="object library name or mesh path")
    parser.add_argument("--strategy", default="igef", choices=ex.STRATEGIES)
    parser.add_argument("--seed", type=int, default=0, help="start position and sensor noise")
    parser.add_argument("--collision", default="coacd", choices=("coacd", "convex_hull"))
    parser.add_argument("--realtime_rate", type=float, default=1.0, help="0: as fast as possible")
    parser.add_argument("--max_contacts", type=int, default=150)
    parser.add_argument(
        "--loop_once", action="store_true", help="run a short exploration headless and exit"
    )
    args = parser.parse_args(argv)

    params = ExplorationSimParams(
        scene=FingertipExplorationParams(object_name=args.object, collision=args.collision),
        max_contacts=5 if args.loop_once else args.max_contacts,
    )
    meshcat = None
    if not args.loop_once:
        from vhdrake.visualization import start_meshcat

        meshcat = start_meshcat()
    try:
        sim = ExplorationSim(params, meshcat=meshcat)
    except (ValueError, FileNotFoundError) as err:
        parser.error(f"--object: {err}")
    if meshcat is not None:
        import numpy as np

        c = sim.X_WO.translation()
        meshcat.SetCameraPose(c + np.array([0.35, -0.35, 0.3]), c)
    result = sim.run(
        args.strategy, args.seed, realtime_rate=0.0 if args.loop_once else args.realtime_rate
    )
    summary = result.to_dict()
    summary.pop("progress")
    summary.pop("contacts")
    print(json.dumps(summary, indent=1))
    if meshcat is not None:
        input("Exploration done; press Enter to exit (Meshcat closes). ")


if __name__ == "__main__":
    main()
