#!/usr/bin/env python3
"""Real-time factor of the ARMAR-6 station: a 3 s hand closing on an object with the arm
holding its pose, without and with the head camera rendering depth at 30 Hz, and the camera's
cost per rendered frame. Goal: real-time factor >= 0.5 with the camera on.

Writes a JSON file (``--json``) with the figures and the scenario used.
"""

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from vhdrake.core import cli
from vhdrake.station import (
    SCENARIO_DIR,
    MakeVhStation,
    fix_station_inputs,
    load_scenario,
    scenario_to_yaml,
)

GOAL_RTF = 0.5


def closing_rtf(scenario, duration):
    """Wall-clock seconds per simulated second, inverted, for closing the hand (fingers and
    thumb commanded to 100 % at t = 0) while the arm holds its pose."""
    station = MakeVhStation(scenario)
    sim = Simulator(station)
    ApplySimulatorConfig(scenario.simulator_config, sim)
    ctx = sim.get_mutable_context()
    fix_station_inputs(station, ctx, finger_command=1.0, thumb_command=1.0)
    sim.Initialize()
    sim.AdvanceTo(0.01)  # first render / solver warm-up excluded
    t0 = time.perf_counter()
    sim.AdvanceTo(0.01 + duration)
    wall = time.perf_counter() - t0
    closure = station.GetOutputPort("hand.tendon_state").Eval(ctx)
    return duration / wall, wall, closure


def camera_cost(scenario, frames):
    """Mean milliseconds to render one depth frame and one colour frame."""
    station = MakeVhStation(scenario)
    ctx = station.CreateDefaultContext()
    fix_station_inputs(station, ctx)
    camera = station.info.head_camera
    plant = station.plant()
    pctx = plant.GetMyMutableContextFromRoot(ctx)
    cctx = camera.GetMyContextFromRoot(ctx)
    q = plant.GetPositions(pctx)
    out = {}
    for port in ("depth_image_32f", "color_image"):
        p = camera.GetOutputPort(port)
        p.Eval(cctx)  # first render sets up the renderer
        times = []
        for k in range(frames):
            q[0] += 1e-7 * (1 if k % 2 else -1)  # new state: the cached image is invalid
            plant.SetPositions(pctx, q)
            t0 = time.perf_counter()
            p.Eval(cctx)
            times.append(time.perf_counter() - t0)
        out[port] = 1000.0 * float(np.mean(times))
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--json", type=cli.output_file(make_parents=True), default=None, help="output JSON path"
    )
    parser.add_argument("--scenario_file", default=str(SCENARIO_DIR / "grasp_cylinder.yaml"))
    parser.add_argument(
        "--scenario_text", default=None, help="scenario YAML applied on top of --scenario_file"
    )
    parser.add_argument("--quick", action="store_true", help="0.5 s instead of 3 s, 5 frames")
    parser.add_argument("--loop_once", action="store_true", help="same as --quick (CI)")
    cli.add_standard_arguments(parser)
    args = parser.parse_args(argv)
    quick = args.quick or args.loop_once
    duration = 0.5 if quick else 3.0
    frames = 5 if quick else 30
    try:
        scenario = load_scenario(args.scenario_file or None, args.scenario_text)
    except (ValueError, FileNotFoundError) as err:
        parser.error(str(err))

    scenario.camera.enabled = False
    rtf_off, wall_off, closure_off = closing_rtf(scenario, duration)
    scenario.camera.enabled = True
    rtf_on, wall_on, closure_on = closing_rtf(scenario, duration)
    cost = camera_cost(scenario, frames)
    result = {
        "sim_seconds": duration,
        "time_step": scenario.plant_config.time_step,
        "camera_rate_hz": scenario.camera.rate_hz,
        "camera_resolution": [scenario.camera.width, scenario.camera.height],
        "rtf_without_camera": rtf_off,
        "rtf_with_camera": rtf_on,
        "wall_seconds_without_camera": wall_off,
        "wall_seconds_with_camera": wall_on,
        "camera_ms_per_frame": cost["depth_image_32f"],
        # Extra wall time per frame in the closed loop (renders interleaved with plant steps
        # run ~2-3x slower than back-to-back renders on this software-rendered EGL machine).
        "camera_ms_per_frame_in_sim": 1000.0
        * (wall_on - wall_off)
        / max(1, round(duration * scenario.camera.rate_hz)),
        "color_ms_per_frame": cost["color_image"],
        "final_tendon_state": [float(x) for x in closure_on],
        "goal_rtf_with_camera": GOAL_RTF,
        "meets_goal": bool(rtf_on >= GOAL_RTF),
        "quick": quick,
        "machine": {
            "cpus": os.cpu_count(),
            "load_average": list(os.getloadavg()),
            "platform": platform.platform(),
        },
        "scenario": scenario_to_yaml(scenario),
    }
    print(
        f"RTF without camera {rtf_off:.2f}, with camera at {scenario.camera.rate_hz:g} Hz "
        f"{rtf_on:.2f} (goal {GOAL_RTF}); depth frame {cost['depth_image_32f']:.1f} ms alone, "
        f"{result['camera_ms_per_frame_in_sim']:.1f} ms in the loop; colour frame "
        f"{cost['color_image']:.1f} ms"
    )
    if args.json:
        path = Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        cli.write_text_atomic(path, json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
