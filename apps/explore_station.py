#!/usr/bin/env python3
"""Stage S2 on the simulated ARMAR-6 station, live in Meshcat: the head camera looks at the
object, then the right hand's open middle fingertip touches it where the GPIS estimate is
most informative and reachable (thesis §4.2.2).

Shown: the station (robot, table, object), the visual cloud (blue), the touches (red, with
normals) and the final estimate mesh (grey). Printed: each touch's contact next to its
geometric version (the same fingertips swept along the same line against the ground truth),
the fingertip that leads there and their distance. ``--loop_once`` runs one touch headless
and exits.
"""

import argparse
import json

import numpy as np

from vhdrake.core.contact import contacts_to_arrays
from vhdrake.station import SCENARIO_DIR, load_scenario
from vhdrake.station.touch_exploration import StationExploration


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario_file", default=str(SCENARIO_DIR / "default.yaml"))
    parser.add_argument(
        "--scenario_text", default=None, help="scenario YAML applied on top of --scenario_file"
    )
    parser.add_argument("--object", default=None, help="object library name (overrides)")
    parser.add_argument("--touches", type=int, default=3)
    parser.add_argument("--max_time", type=float, default=60.0, help="simulated s")
    parser.add_argument("--loop_once", action="store_true", help="1 touch headless, then exit")
    args = parser.parse_args(argv)
    try:
        scenario = load_scenario(args.scenario_file or None, args.scenario_text)
    except (ValueError, FileNotFoundError) as err:
        parser.error(str(err))
    if args.object is not None:
        scenario.object.name, scenario.object.params = args.object, {}
        scenario.object.collision = "convex_hull"
    if args.touches < 0:
        parser.error(f"--touches: expected ≥ 0, got {args.touches}")
    meshcat = None
    if not args.loop_once:
        from vhdrake.visualization import start_meshcat

        meshcat = start_meshcat()
    try:
        s2 = StationExploration(scenario, meshcat=meshcat)
    except ValueError as err:
        parser.error(str(err))
    touches = 1 if args.loop_once else args.touches
    result = s2.run(touches, max_time=args.max_time, realtime_rate=0.0 if meshcat is None else 1.0)
    fingertips = [t.body for t in s2.supervisor.fingertips]
    compared = []
    for record, geo in zip(result.touches, s2.geometric_touches(result), strict=True):
        row = {"target": record.plan.target.round(4).tolist(), "contact": None}
        if record.contact is not None:
            row["contact"] = record.contact.p_W.round(4).tolist()
        if geo is not None:
            row["geometric"] = geo.contact.p_W.round(4).tolist()
            row["geometric_finger"] = fingertips[geo.sphere]
        if record.contact is not None and geo is not None:
            error = np.linalg.norm(record.contact.p_W - geo.contact.p_W)
            row["agreement_mm"] = round(1000 * float(error), 2)
        compared.append(row)
    print(
        json.dumps(
            {
                "reason": result.reason,
                "contacts": [c.p_W.round(4).tolist() for c in result.contacts],
                "touches": compared,
                "plans": len(result.plans),
                "misses": result.misses,
                "unreachable": len(result.unreachable),
                "sim_time": round(result.sim_time, 2),
            },
            indent=1,
        )
    )
    if meshcat is not None:
        from vhdrake.visualization import (
            draw_contacts,
            draw_mesh,
            draw_points,
            serve_until_interrupted,
        )

        if result.visual is not None:
            draw_points(meshcat, "/vhdrake/s2/visual", result.visual[0], np.array([0.2, 0.4, 1.0]))
        cp, cn = contacts_to_arrays(result.contacts)
        if len(cp):
            draw_contacts(meshcat, "/vhdrake/s2/contacts", cp, cn)
        if result.estimate.mesh is not None:
            draw_mesh(meshcat, "/vhdrake/s2/estimate", result.estimate.mesh)
        serve_until_interrupted()


if __name__ == "__main__":
    main()
