#!/usr/bin/env python3
"""The visuo-haptic grasp of an unknown object on the simulated ARMAR-6, live in Meshcat.

One Drake diagram (``vhdrake.station.grasp_pipeline.StationGrasping``) runs the thesis's
pipeline (§4.2, S1–S6): the head camera's cloud (S1, orange), touches on the unseen back (S2,
blue boxes with normals), one GPIS fusing both (S3, grey), 500 grasp candidates on its mesh
(S4) coloured by their rating (S5; red low → green high), the best one the right arm reaches
(the kinematic hand in translucent green), and ARMAR-6 executing it: approach, descent until
the wrist F/T feels contact, the coordinated closing of fingers, thumb and wrist, lift and
hold. The control panel shows the colour legend and the supervisor's mode as it runs. At the
end the app prints the verdict (the wrist F/T's and the ground truth's) and the time spent per
mode, and keeps serving Meshcat until Ctrl-C. ``--loop_once`` runs headless and exits;
``--record PATH.html`` saves the run as one HTML file that replays in any browser.

``--object`` takes a robot-validation label (``vhdrake.objects.ROBOT_VALIDATION_SET``, with
the masses of thesis Table 4.6), a library name or a mesh file (``.obj/.stl/.ply``, in m).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from vhdrake import objects
from vhdrake.control.grasp_trajectory import COORDINATED_KEY_POINTS, NAIVE_KEY_POINTS
from vhdrake.core import cli
from vhdrake.learning.rater import RATER_NAMES, rater_by_name
from vhdrake.station import SCENARIO_DIR, load_scenario
from vhdrake.station.grasp_pipeline import StationGrasping, set_grasp_object
from vhdrake.systems.supervisors.grasp_status import GraspMode
from vhdrake.systems.supervisors.grasp_supervisor_params import (
    FULL_PITCH,
    PITCH_FALLBACK,
    GraspSupervisorParams,
)
from vhdrake.visualization import (
    add_meshcat_arguments,
    draw_legend,
    finish_meshcat,
    meshcat_from_args,
    start_recording,
)

DEFAULT_OBJECT = "multimeter"  # a 9 × 18 × 5 cm box of 0.4 kg (Table 4.6)
LEGEND_ROLES = ("station", "visual", "contacts", "estimate", "grasp_ratings", "chosen_hand")


class LiveView:
    """Draws the pipeline's products into Meshcat as the supervisor reaches them."""

    def __init__(self, meshcat, pipeline: StationGrasping):
        self.meshcat, self.pipeline = meshcat, pipeline
        self.mode: GraspMode | None = None
        self.drawn: set[str] = set()
        self.button: str | None = None  # the control panel's mode line

    def __call__(self, context, status) -> None:
        if status.mode is not self.mode:
            self.mode = status.mode
            note = status.log[-1].note if status.log else ""  # (the supervisor logs it)
            if self.meshcat is not None:
                self._draw(context, status, note)

    def _draw(self, context, status, note: str) -> None:
        from vhdrake.visualization import CHOSEN_GREEN, draw_contacts, draw_estimate
        from vhdrake.visualization.grasps import draw_cloud, draw_hand, draw_rated_candidates

        m, g = self.meshcat, self.pipeline
        if self.button is not None:
            m.DeleteButton(self.button)
        self.button = f"mode: {status.mode.value.upper()} - {note[:60]}"
        m.AddButton(self.button)
        touch = g.touch.supervisor.status_output_port().Eval(
            g.touch.supervisor.GetMyContextFromRoot(context)
        )
        if "cloud" not in self.drawn and touch.visual is not None:
            draw_cloud(m, "/vhdrake/grasp/visual_cloud", touch.visual[0], size=0.004)
            self.drawn.add("cloud")
        if status.estimate is not None and "estimate" not in self.drawn:
            contacts = g.touch.detector.contacts_output_port().Eval(
                g.touch.detector.GetMyContextFromRoot(context)
            )
            if contacts:
                draw_contacts(
                    m,
                    "/vhdrake/grasp/contacts",
                    np.array([c.p_W for c in contacts]),
                    np.array([c.n_W for c in contacts]),
                )
            draw_estimate(m, "/vhdrake/grasp/estimate", status.estimate, color_by_variance=False)
            self.drawn.add("estimate")
        if status.scores and "candidates" not in self.drawn:
            cands = g.planner.candidates_output_port().Eval(g.planner.GetMyContextFromRoot(context))
            X = np.stack([c.X_WT for c in cands])
            draw_rated_candidates(m, "/vhdrake/grasp/candidates", X, np.array(status.scores))
            self.drawn.add("candidates")
        if status.chosen is not None and status.mode is GraspMode.APPROACH:
            cands = g.planner.candidates_output_port().Eval(g.planner.GetMyContextFromRoot(context))
            c = cands[status.chosen]
            draw_hand(
                m,
                "/vhdrake/grasp/chosen",
                g.planner.hand,
                c.X_WT,
                c.theta,
                CHOSEN_GREEN,
            )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--scenario_file", default=str(SCENARIO_DIR / "grasp.yaml"))
    parser.add_argument("--scenario_text", default=None, help="YAML on top of --scenario_file")
    parser.add_argument("--object", default=DEFAULT_OBJECT, help="label, library name or mesh")
    parser.add_argument(
        "--touches", type=cli.nonnegative_int, default=1, help="S2 touches (1 as on the robot)"
    )
    parser.add_argument("--rater", choices=RATER_NAMES, default="epsilon")
    parser.add_argument("--close", choices=("coordinated", "naive"), default="coordinated")
    parser.add_argument(
        "--seed", type=cli.nonnegative_int, default=0, help="sensor noise and planners"
    )
    cli.add_grasp_selection_arguments(parser)
    parser.add_argument(
        "--max_time", type=cli.positive_float, default=150.0, help="simulated s (%(default)s)"
    )
    parser.add_argument("--loop_once", action="store_true", help="run headless once and exit")
    parser.add_argument(
        "--json", type=cli.output_file(), default=None, help="write the verdict and timings here"
    )
    parser.add_argument(
        "--graphviz", type=cli.output_file(".dot"), default=None, help="write the diagram here"
    )
    add_meshcat_arguments(parser)  # --meshcat_host, --meshcat_port, --record, --hold
    cli.add_debug_argument(parser)
    cli.add_standard_arguments(parser, objects, ("validation", *cli.LIBRARY_GROUPS))
    args = parser.parse_args(argv)
    try:
        scenario = load_scenario(args.scenario_file or None, args.scenario_text)
    except (ValueError, FileNotFoundError) as err:
        parser.error(str(err))
    try:
        rater = rater_by_name(args.rater, scenario.table.top_height)
    except ValueError as err:
        parser.error(f"--rater {args.rater}: {err}")
    try:
        name = set_grasp_object(scenario, args.object)
    except ValueError as err:
        parser.error(f"--object: {err}")
    meshcat = meshcat_from_args(args)  # fails here, before the run, if the port is taken
    if meshcat is not None:
        meshcat.SetCameraPose([1.6, -0.9, 1.55], [0.6, -0.15, 0.9])
        draw_legend(meshcat, LEGEND_ROLES)
    key_points = COORDINATED_KEY_POINTS if args.close == "coordinated" else NAIVE_KEY_POINTS
    try:
        pipeline = StationGrasping(
            scenario,
            rater=rater,
            key_points=key_points,
            params=GraspSupervisorParams(
                top_only=not args.any_approach,
                min_tilt=args.min_tilt,
                descend_to_contact=args.descend_to_contact,
                pitch_scales=PITCH_FALLBACK if args.pitch_fallback else FULL_PITCH,
            ),
            priors=args.priors,
            robust_pool=args.robust_pool,
            footprint=args.footprint,
            meshcat=meshcat,
        )
    except ValueError as err:
        parser.error(str(err))
    if args.graphviz:
        Path(args.graphviz).write_text(pipeline.diagram.GetGraphvizString(max_depth=1))
        print(f"Diagram: {args.graphviz} (render with `dot -Tsvg`)")
    print(f"Grasping {name} ({args.touches} touches, {args.rater} rater, {args.close} close)")
    start_recording(meshcat, args)
    t0 = time.perf_counter()
    result = pipeline.run(
        args.touches, max_time=args.max_time, monitor=LiveView(meshcat, pipeline), seed=args.seed
    )
    wall = time.perf_counter() - t0
    s = result.status
    report = {
        "object": name,
        "verdict": s.verdict,
        "reason": s.reason,
        "lifted": result.lifted,
        "ground_truth": result.outcome,
        "failure": result.failure,
        "weight_N": None if s.weight_N is None else round(s.weight_N, 3),
        "touches": len(result.contacts),
        "candidates": len(result.candidates),
        "sim_s": {k: round(v, 2) for k, v in result.sim_s.items()},
        "wall_s": {k: round(v, 2) for k, v in result.wall_s.items()},
        "total_wall_s": round(wall, 1),
        "total_sim_s": round(result.sim_time, 1),
    }
    print(f"\nVerdict: {s.verdict} ({s.reason}); ground truth: {result.outcome}")
    if not result.lifted:
        print(f"failure mode: {result.failure}")
    print("time per mode (simulated s / wall s):")
    for mode in GraspMode:
        if mode.value in result.sim_s or mode.value in result.wall_s:
            sim, w = result.sim_s.get(mode.value, 0.0), result.wall_s.get(mode.value, 0.0)
            print(f"  {mode.value:9s} {sim:6.1f} / {w:6.1f}")
    if args.json:
        cli.write_text_atomic(args.json, json.dumps(report, indent=1) + "\n")
    finish_meshcat(meshcat, args)  # saves --record, then serves (Ctrl-C) or holds --hold s
    return 0


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
