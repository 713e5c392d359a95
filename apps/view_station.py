#!/usr/bin/env python3
"""ARMAR-6 at the table with one object, simulated and shown in Meshcat.

Meshcat controls: one slider per right-arm joint (the joint targets are turned into a hand pose
by forward kinematics and tracked by the Cartesian/null-space controller, so the null-space
term stays active), finger and thumb tendon sliders (0 open – 1 closed) and "Close hand" /
"Open hand" buttons; Ctrl-C (or the "Stop" button) quits. ``--loop_once`` simulates a short
closing and exits (headless unless ``--record`` or ``--hold``). The control panel starts with
the colour legend.
"""

import argparse
import sys
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from vhdrake.core import cli
from vhdrake.robot import armar6 as A
from vhdrake.station import (
    SCENARIO_DIR,
    MakeVhStation,
    fix_station_inputs,
    load_scenario,
)
from vhdrake.systems.controllers.cartesian_nullspace_controller import ArmKinematics
from vhdrake.visualization import (
    add_meshcat_arguments,
    draw_legend,
    finish_meshcat,
    meshcat_from_args,
    save_recording,
    start_recording,
)

CAMERA = ([1.6, -0.9, 1.55], [0.6, -0.15, 0.9])  # eye and target in W, m: the table and robot


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--scenario_file", default=str(SCENARIO_DIR / "default.yaml"), help="scenario YAML"
    )
    parser.add_argument(
        "--scenario_text", default=None, help="scenario YAML applied on top of --scenario_file"
    )
    parser.add_argument("--loop_once", action="store_true", help="run once headless and exit")
    parser.add_argument(
        "--duration",
        type=cli.positive_duration,
        default=float("inf"),
        help="simulated s (default: until stopped)",
    )
    add_meshcat_arguments(parser)
    cli.add_debug_argument(parser)
    cli.add_standard_arguments(parser)
    args = parser.parse_args(argv)

    try:
        scenario = load_scenario(args.scenario_file or None, args.scenario_text)
    except (ValueError, FileNotFoundError) as err:
        parser.error(cli.one_line(err))
    meshcat = meshcat_from_args(args)
    try:
        station = MakeVhStation(scenario, meshcat=meshcat)
    except (ValueError, FileNotFoundError) as err:
        parser.error(cli.one_line(err))
    if meshcat is not None:
        meshcat.SetCameraPose(*CAMERA)
        draw_legend(meshcat, ("station",))
    start_recording(meshcat, args)
    plant = station.plant()
    sim = Simulator(station)
    ApplySimulatorConfig(scenario.simulator_config, sim)
    ctx = sim.get_mutable_context()
    pctx = plant.GetMyContextFromRoot(ctx)
    arm = A.arm_joint_names("right")
    kin = ArmKinematics(plant, arm, plant.GetFrameByName("right_tcp"))
    q0 = plant.GetPositions(pctx)
    fix_station_inputs(station, ctx)

    if args.loop_once:
        fix_station_inputs(station, ctx, finger_command=0.5, thumb_command=0.3)
        sim.AdvanceTo(0.2)
        state = station.GetOutputPort("hand.tendon_state").Eval(ctx)
        print(f"view_station: simulated 0.2 s; tendon state {np.round(state, 3)}")
        finish_meshcat(meshcat, args)
        return 0

    for name in arm:
        j = plant.GetJointByName(name)
        lo, hi = j.position_lower_limits()[0], j.position_upper_limits()[0]
        q = q0[j.position_start()]
        lo, hi = max(lo, q - np.pi), min(hi, q + np.pi)
        meshcat.AddSlider(name, lo, hi, 0.01, q)
    meshcat.AddSlider("finger_command", 0.0, 1.0, 0.01, scenario.hand.finger_command)
    meshcat.AddSlider("thumb_command", 0.0, 1.0, 0.01, scenario.hand.thumb_command)
    meshcat.AddButton("Close hand")
    meshcat.AddButton("Open hand")
    meshcat.AddButton("Stop")
    print("Press 'Stop' in Meshcat or Ctrl-C to quit.", flush=True)
    sim.set_target_realtime_rate(scenario.simulator_config.target_realtime_rate or 1.0)
    try:
        _interact(meshcat, sim, station, kin, q0, arm, args.duration)
    except KeyboardInterrupt:
        pass
    meshcat.DeleteAddedControls()
    if args.record is not None:  # "Stop" ends the app: save, but serve no longer
        save_recording(meshcat, args.record)
    return 0


def _interact(meshcat, sim, station, kin, q0, arm, duration) -> None:
    """Track the sliders and buttons until ``duration`` simulated s or "Stop"."""
    ctx = sim.get_mutable_context()
    clicks = {"Close hand": 0, "Open hand": 0}
    step = 0.05
    while ctx.get_time() < duration and meshcat.GetButtonClicks("Stop") < 1:
        for b in clicks:
            n = meshcat.GetButtonClicks(b)
            if n > clicks[b]:
                clicks[b] = n
                value = 1.0 if b == "Close hand" else 0.0
                meshcat.SetSliderValue("finger_command", value)
                meshcat.SetSliderValue("thumb_command", value)
        q = q0.copy()
        q[kin.q_indices] = [meshcat.GetSliderValue(n) for n in arm]
        kin.set_positions(q)
        fix_station_inputs(
            station,
            ctx,
            X_WG_desired=kin.pose(),
            finger_command=meshcat.GetSliderValue("finger_command"),
            thumb_command=meshcat.GetSliderValue("thumb_command"),
        )
        sim.AdvanceTo(ctx.get_time() + step)
        time.sleep(0.0)


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
