"""GPIS with and without surface normals, live in Meshcat (thesis §3.2, Fig 3.12).

Contacts sampled on a ground-truth object (yellow) arrive one by one; two GpisEstimator systems
fuse them — with normals (left, thesis §3.2.2) and without (right, Williams & Fitzgibbon) — and
their meshes are drawn coloured by posterior variance (green certain, red uncertain). Contacts
are blue boxes with normal lines (Table 3.4); the control panel shows this legend.
``--loop_once`` runs once as fast as possible and exits; ``--record PATH.html`` saves the run
as one HTML file.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from vhdrake import objects
from vhdrake.core import cli
from vhdrake.core.contact import Contact
from vhdrake.perception.tactile_noise import perturb_normals, perturb_positions
from vhdrake.surface.estimate import GpisParams
from vhdrake.systems.estimators.gpis_estimator import AddGpisEstimator
from vhdrake.systems.sensors.contact_replay import ContactReplay
from vhdrake.systems.visualizers.gpis_meshcat_visualizer import GpisMeshcatVisualizer
from vhdrake.visualization import (
    OBJECT_YELLOW,
    add_meshcat_arguments,
    draw_legend,
    draw_mesh,
    finish_meshcat,
    meshcat_from_args,
    start_recording,
)


def make_contacts(obj, n, seed, position_noise, normal_noise_deg, period):
    rng = np.random.default_rng(seed)
    points, normals = objects.sample_surface(obj, n, rng)
    points = perturb_positions(points, position_noise, rng)
    normals = perturb_normals(normals, normal_noise_deg, rng)
    return [
        Contact(p_W=p, n_W=m, time=i * period, source="sampled")
        for i, (p, m) in enumerate(zip(points, normals, strict=True))
    ]


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--object", default="011_banana", help="object library name or mesh path")
    parser.add_argument(
        "--contacts", type=cli.positive_int, default=30, help="number of contacts (%(default)s)"
    )
    parser.add_argument("--seed", type=cli.nonnegative_int, default=0)
    parser.add_argument("--position_noise", type=cli.nonnegative_float, default=0.0, help="RMS, m")
    parser.add_argument(
        "--normal_noise_deg", type=cli.nonnegative_float, default=0.0, help="RMS, degrees"
    )
    parser.add_argument(
        "--touch_period", type=cli.positive_float, default=0.25, help="s between contacts"
    )
    parser.add_argument(
        "--resolution",
        type=cli.int_in_range(4, 256),
        default=40,
        help="marching-cubes samples (%(default)s)",
    )
    parser.add_argument("--loop_once", action="store_true", help="run once headless and exit")
    add_meshcat_arguments(parser)
    cli.add_debug_argument(parser)
    cli.add_standard_arguments(parser, objects)
    args = parser.parse_args(argv)

    try:
        obj = objects.load(args.object, collision="convex_hull")
    except (ValueError, FileNotFoundError) as err:
        parser.error(f"--object: {err}")
    contacts = make_contacts(
        obj, args.contacts, args.seed, args.position_noise, args.normal_noise_deg, args.touch_period
    )
    meshcat = meshcat_from_args(args, always=True)  # the estimators draw into it
    draw_legend(meshcat, ("object", "variance", "contacts"))
    offset = 0.6 * float(np.max(obj.mesh.extents)) + 0.05
    lift = 0.01 - float(obj.mesh.bounds[0, 2])  # rest both copies just above the grid
    X_left, X_right = RigidTransform([0, -offset, lift]), RigidTransform([0, offset, lift])
    meshcat.SetCameraPose(np.array([2.2 * offset, 0.0, 1.6 * offset]), np.array([0, 0, lift]))

    builder = DiagramBuilder()
    replay = builder.AddSystem(ContactReplay(contacts))
    replay.set_name("contact_replay")
    for label, use_normals, X in (
        ("with_normals", True, X_left),
        ("without_normals", False, X_right),
    ):
        params = GpisParams(use_normals=use_normals, mesh_resolution=args.resolution)
        estimator = AddGpisEstimator(
            builder, params, update_period=args.touch_period / 2, name=f"gpis_{label}"
        )
        builder.Connect(replay.contacts_output_port(), estimator.contacts_input_port())
        viz = builder.AddSystem(GpisMeshcatVisualizer(meshcat, f"/vhdrake/{label}", X_WM=X))
        viz.set_name(f"meshcat_{label}")
        builder.Connect(estimator.estimate_output_port(), viz.estimate_input_port())
        draw_mesh(meshcat, f"/vhdrake/{label}/object", obj.mesh, OBJECT_YELLOW, X_WM=X)
    diagram = builder.Build()
    diagram.set_name("gpis_demo")

    print("Left: with normals, right: without.", flush=True)
    simulator = Simulator(diagram)
    simulator.set_target_realtime_rate(0.0 if args.loop_once else 1.0)
    start_recording(meshcat, args)
    simulator.Initialize()
    simulator.AdvanceTo(args.contacts * args.touch_period)
    context = simulator.get_context()
    for label in ("with_normals", "without_normals"):
        est = (
            diagram.GetSubsystemByName(f"gpis_{label}")
            .estimate_output_port()
            .Eval(diagram.GetSubsystemByName(f"gpis_{label}").GetMyContextFromRoot(context))
        )
        n_tri = 0 if est.mesh is None else len(est.mesh.faces)
        print(f"{label}: {est.num_contacts} contacts, mesh {n_tri} triangles, {est.status}")
    finish_meshcat(meshcat, args)
    return 0


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
