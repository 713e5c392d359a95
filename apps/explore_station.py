#!/usr/bin/env python3
"""Stage S2 on the simulated ARMAR-6 station, live in Meshcat: the head camera looks at the
object, then the right hand's open middle fingertip touches it where the GPIS estimate is
most informative and reachable (thesis §4.2.2).

Shown: the station (robot, table, object), the depth image's points around the object (full
resolution, grey dots), the visual cloud (orange), the touches (blue boxes with normals), the
final estimate (grey) and, with ``--show_free``, the free-space evidence (cyan); the control
panel shows the colour legend. ``--priors``: the GPIS uses
the scene priors of ``apps/bench_fusion.py --priors`` (support plane and contacts, R ≥ 0.3 m,
the camera's free space; not in the thesis). Printed (JSON): each touch's contact next to its
geometric version (the same fingertips swept along the same line against the ground truth),
the fingertip that leads there and their distance, and the estimate's surface RMSE against
the ground truth (mm). ``--loop_once`` runs one touch as fast as possible and exits
(``--touches 0``: none; headless unless ``--record`` or ``--hold``); otherwise Meshcat is
served until Ctrl-C.
"""

import argparse
import json
import sys

import numpy as np
import trimesh

from vhdrake import objects
from vhdrake.core import cli
from vhdrake.core.contact import contacts_to_arrays
from vhdrake.experiments.metrics import surface_error
from vhdrake.station import SCENARIO_DIR, load_scenario
from vhdrake.station.touch_exploration import StationExploration
from vhdrake.visualization import (
    DEPTH_GREY,
    FREE_CYAN,
    VISUAL_ORANGE,
    add_meshcat_arguments,
    draw_legend,
    finish_meshcat,
    meshcat_from_args,
    start_recording,
)
from vhdrake.visualization.colors import rgb, rgb255


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--scenario_file", default=str(SCENARIO_DIR / "default.yaml"))
    parser.add_argument(
        "--scenario_text", default=None, help="scenario YAML applied on top of --scenario_file"
    )
    parser.add_argument("--object", default=None, help="object library name (overrides)")
    parser.add_argument("--touches", type=cli.nonnegative_int, default=3, help="(%(default)s)")
    parser.add_argument(
        "--max_time", type=cli.positive_float, default=60.0, help="simulated s (%(default)s)"
    )
    parser.add_argument("--loop_once", action="store_true", help="1 touch headless, then exit")
    parser.add_argument(
        "--priors", action="store_true", help="scene priors in the GPIS (bench_fusion --priors)"
    )
    parser.add_argument(
        "--show_free", action="store_true", help="draw the free-space evidence (with --priors)"
    )
    parser.add_argument(
        "--json", type=cli.output_file(".json"), default=None, help="write the report here"
    )
    add_meshcat_arguments(parser)
    cli.add_debug_argument(parser)
    cli.add_standard_arguments(parser, objects)
    args = parser.parse_args(argv)
    try:
        scenario = load_scenario(args.scenario_file or None, args.scenario_text)
    except (ValueError, FileNotFoundError) as err:
        parser.error(str(err))
    if args.object is not None:
        scenario.object.name, scenario.object.params = args.object, {}
        scenario.object.collision = "convex_hull"
    if args.show_free and not args.priors:
        parser.error("--show_free: the free-space evidence is used only with --priors")
    meshcat = meshcat_from_args(args)
    if meshcat is not None:
        roles = ["station", "depth", "visual", "contacts", "estimate"]
        draw_legend(meshcat, roles + (["free_space"] if args.show_free else []))
    try:
        s2 = StationExploration(scenario, meshcat=meshcat, priors=args.priors)
    except ValueError as err:
        parser.error(str(err))
    touches = min(1, args.touches) if args.loop_once else args.touches
    start_recording(meshcat, args)
    realtime_rate = 0.0 if meshcat is None or args.loop_once else 1.0
    result = s2.run(touches, max_time=args.max_time, realtime_rate=realtime_rate)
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
    rmse_mm = None
    if result.estimate.mesh is not None and len(result.estimate.mesh.faces):
        obj = s2.station.info.object_model
        truth_W = trimesh.Trimesh(result.X_WO.multiply(obj.mesh.vertices.T).T, obj.mesh.faces)
        rmse_mm = round(1e3 * surface_error(result.estimate.mesh, truth_W).rmse, 2)
    free = result.free_space
    report = {
        "reason": result.reason,
        "contacts": [c.p_W.round(4).tolist() for c in result.contacts],
        "touches": compared,
        "plans": len(result.plans),
        "misses": result.misses,
        "unreachable": len(result.unreachable),
        "sim_time": round(result.sim_time, 2),
        "priors": args.priors,
        "free_points": None if free is None else len(free[0]),
        "rmse_mm": rmse_mm,
    }
    print(json.dumps(report, indent=1))
    if args.json is not None:
        cli.write_text_atomic(args.json, json.dumps(report, indent=1) + "\n")
    if meshcat is not None:
        from vhdrake.visualization import draw_contacts, draw_estimate, draw_points

        c = result.X_WO.translation()
        meshcat.SetCameraPose(c + np.array([0.45, -0.55, 0.45]), c)  # frames the object
        from vhdrake.visualization.grasps import draw_cloud

        if result.visual is not None:
            draw_points(meshcat, "/vhdrake/s2/visual", result.visual[0], rgb(VISUAL_ORANGE))
            if result.view is not None:  # the depth image's points near the object, every pixel
                dense = result.view.points_W()
                lo, hi = result.visual[0].min(axis=0) - 0.03, result.visual[0].max(axis=0) + 0.03
                near = np.all((dense > lo) & (dense < hi), axis=1)
                draw_cloud(
                    meshcat, "/vhdrake/s2/depth_points", dense[near], rgb255(DEPTH_GREY), 0.002
                )
        if args.show_free and free is not None and len(free[0]):
            draw_cloud(meshcat, "/vhdrake/s2/free_space", free[0], rgb255(FREE_CYAN), 0.004)
        cp, cn = contacts_to_arrays(result.contacts)
        if len(cp):
            draw_contacts(meshcat, "/vhdrake/s2/contacts", cp, cn)
        if result.estimate.mesh is not None:
            draw_estimate(meshcat, "/vhdrake/s2/estimate", result.estimate, color_by_variance=False)
    finish_meshcat(meshcat, args)
    return 0


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
