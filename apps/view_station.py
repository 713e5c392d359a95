#!/usr/bin/env python3
"""ARMAR-6 at the table with one object, simulated and shown in Meshcat.

Meshcat controls: one slider per right-arm joint (the joint targets are turned into a hand pose
by forward kinematics and tracked by the Cartesian/null-space controller, so the null-space
term stays active), finger and thumb tendon sliders (0 open – 1 closed) and "Close hand" /
"Open hand" buttons. ``--loop_once`` simulates a short closing headless and exits.
"""

import argparse
import sys
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from vhdrake.robot import armar6 as A
from vhdrake.station import (
    SCENARIO_DIR,
    MakeVhStation,
    fix_station_inputs,
    load_scenario,
)
from vhdrake.systems.controllers.cartesian_nullspace_controller import ArmKinematics
from vhdrake.visualization import start_meshcat


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--scenario_file", default=str(SCENARIO_DIR / "default.yaml"), help="scenario YAML"
    )
    parser.add_argument(
        "--scenario_text", default=None, help="scenario YAML applied on top of --scenario_file"
    )
    parser.add_argument("--loop_once", action="store_true", help="run once headless and exit")
    parser.add_argument("--duration", type=float, default=float("inf"), help="sim seconds")
    args = parser.parse_args(argv)

    try:
        scenario = load_scenario(args.scenario_file or None, args.scenario_text)
    except (ValueError, FileNotFoundError) as err:
        parser.error(str(err))
    meshcat = start_meshcat()
    station = MakeVhStation(scenario, meshcat=meshcat)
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
    print(f"Open {meshcat.web_url()} in a browser. Press 'Stop' to quit.")
    clicks = {"Close hand": 0, "Open hand": 0}
    sim.set_target_realtime_rate(scenario.simulator_config.target_realtime_rate or 1.0)
    step = 0.05
    while ctx.get_time() < args.duration and meshcat.GetButtonClicks("Stop") < 1:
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
    meshcat.DeleteAddedControls()
    return 0


if __name__ == "__main__":
    sys.exit(main())
