"""Next-best-touch tactile exploration of one object, live in Meshcat (thesis §3.1, §3.6.1).

A free fingertip explores an object with the RND, GP-V or IGEF strategy until 80 % of its
surface lies within 2 cm of a touch (or 10 touches add nothing). Colours follow Table 3.4:
contacts are small blue boxes with normal lines, the travelled path a blue curve, the GPIS
estimate grey, the object yellow, and the last rated candidates red (low) to green (high);
the control panel shows this legend.
``--loop_once`` runs a short exploration (5 contacts) as fast as possible and exits (headless
unless ``--record`` or ``--hold``); otherwise Meshcat is served until Ctrl-C.
"""

from __future__ import annotations

import argparse
import json
import sys

from vhdrake import exploration as ex
from vhdrake import objects
from vhdrake.core import cli
from vhdrake.experiments.exploration_sim import ExplorationSim, ExplorationSimParams
from vhdrake.station.fingertip_exploration import FingertipExplorationParams
from vhdrake.visualization import (
    add_meshcat_arguments,
    draw_legend,
    finish_meshcat,
    meshcat_from_args,
    start_recording,
)

# What Meshcat shows (the control panel's legend, vhdrake.visualization.colors.LEGEND).
LEGEND_ROLES = (
    "object",
    "estimate",
    "contacts",
    "fingertip",
    "path",
    "plan",
    "touch_candidates",
)


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--object", default="sphere", help="object library name or mesh path")
    parser.add_argument("--strategy", default="igef", choices=ex.STRATEGIES)
    parser.add_argument(
        "--seed", type=cli.nonnegative_int, default=0, help="start position and sensor noise"
    )
    parser.add_argument("--collision", default="coacd", choices=("coacd", "convex_hull"))
    parser.add_argument(
        "--realtime_rate",
        type=cli.nonnegative_float,
        default=1.0,
        help="simulated s per wall s (0: as fast as possible; default %(default)s)",
    )
    parser.add_argument(
        "--max_contacts", type=cli.positive_int, default=150, help="(default %(default)s)"
    )
    parser.add_argument(
        "--json", type=cli.output_file(".json"), default=None, help="write the summary here"
    )
    parser.add_argument("--loop_once", action="store_true", help="run a short exploration and exit")
    add_meshcat_arguments(parser)
    cli.add_debug_argument(parser)
    cli.add_standard_arguments(parser, objects)
    args = parser.parse_args(argv)

    params = ExplorationSimParams(
        scene=FingertipExplorationParams(object_name=args.object, collision=args.collision),
        max_contacts=5 if args.loop_once else args.max_contacts,
    )
    meshcat = meshcat_from_args(args)
    try:
        sim = ExplorationSim(params, meshcat=meshcat)
    except (ValueError, FileNotFoundError) as err:
        parser.error(f"--object: {err}")
    if meshcat is not None:
        import numpy as np

        c, size = sim.X_WO.translation(), float(np.max(sim.object.mesh.extents))
        eye = np.array([1.0, -1.0, 0.85]) / np.linalg.norm([1.0, -1.0, 0.85])
        meshcat.SetCameraPose(c + max(0.25, 3.5 * size) * eye, c)  # the object fills the view
        draw_legend(meshcat, LEGEND_ROLES)
    start_recording(meshcat, args)
    result = sim.run(
        args.strategy, args.seed, realtime_rate=0.0 if args.loop_once else args.realtime_rate
    )
    summary = result.to_dict()
    summary.pop("progress")
    summary.pop("contacts")
    print(json.dumps(summary, indent=1))
    if args.json is not None:
        cli.write_text_atomic(args.json, json.dumps(summary, indent=1) + "\n")
    finish_meshcat(meshcat, args)
    return 0


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
