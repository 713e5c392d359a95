"""Grasp candidates on the visuo-haptic estimate, coloured by their true P(FC) (thesis Fig 4.8).

A test object rests on the station's table. The head camera renders it and S1 extracts ~100
points with normals (orange); S2's next-best-touch planner touches its unseen back once (blue),
executed geometrically against the ground truth (``vhdrake.station.grasp_scene.sense_scene``;
``--standin`` samples both from the ground-truth mesh instead, without rendering). A Diagram
with the pipeline's ``GpisEstimator`` and ``GraspPlanner`` fuses them
and plans candidates on the GPIS mesh (grey); each candidate is then labelled with P(FC) on the
ground truth (yellow, translucent) and drawn as an arrow along its approach: green where
P(FC) > 0.8, red otherwise. The kinematic hand is shown at the best candidate, closed on the
ground truth. ``--priors`` fuses with the scene priors (the table plane and the camera's free
space, as ``bench_fusion --priors``); Meshcat then also
shows the depth image's points around the object (full resolution, grey) and, with
``--show_free``, the free-space evidence (cyan). The control panel shows the colour legend.
``--loop_once`` runs once and exits;
``--record PATH.html`` saves the scene as one HTML file.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.perception import PointCloud
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource

from vhdrake import objects
from vhdrake.core import cli
from vhdrake.core.contact import Contact
from vhdrake.grasping.candidates import PlannerParams, candidate_poses, candidate_preshapes
from vhdrake.grasping.hand import HandModel
from vhdrake.grasping.quality import force_closure_probabilities
from vhdrake.grasping.sdf import MeshSdf
from vhdrake.grasping.support import SupportPlane
from vhdrake.perception.free_space import object_free_evidence
from vhdrake.perception.object_cloud import make_point_cloud
from vhdrake.station.grasp_scene import TABLE_HEIGHT, make_scene, sense_scene
from vhdrake.surface.estimate import GpisParams
from vhdrake.systems.estimators.gpis_estimator import AddGpisEstimator
from vhdrake.systems.planners.grasp_planner import AddGraspPlanner
from vhdrake.visualization import (
    CHOSEN_GREEN,
    DEPTH_GREY,
    FREE_CYAN,
    OBJECT_YELLOW,
    add_meshcat_arguments,
    draw_contacts,
    draw_estimate,
    draw_legend,
    draw_mesh,
    finish_meshcat,
    meshcat_from_args,
    start_recording,
)
from vhdrake.visualization.colors import rgb255
from vhdrake.visualization.grasps import draw_candidate_arrows, draw_cloud, draw_hand


def build(
    cloud: PointCloud,
    contacts: list[Contact],
    params: PlannerParams,
    hand,
    gpis=None,
    free=None,
    support_z=None,
):
    builder = DiagramBuilder()
    cloud_src = builder.AddSystem(ConstantValueSource(AbstractValue.Make(cloud)))
    cloud_src.set_name("camera_cloud")
    touch_src = builder.AddSystem(ConstantValueSource(AbstractValue.Make(contacts)))
    touch_src.set_name("touches")
    estimator = AddGpisEstimator(builder, gpis or GpisParams())
    if free is not None:  # (points, distances): outside evidence
        free_src = builder.AddSystem(ConstantValueSource(AbstractValue.Make(free)))
        free_src.set_name("free_space")
        builder.Connect(free_src.get_output_port(), estimator.free_space_input_port())
    planner = AddGraspPlanner(builder, params, hand, support_z=support_z)
    builder.Connect(cloud_src.get_output_port(), estimator.visual_cloud_input_port())
    builder.Connect(touch_src.get_output_port(), estimator.contacts_input_port())
    builder.Connect(estimator.estimate_output_port(), planner.estimate_input_port())
    builder.ExportOutput(estimator.estimate_output_port(), "gpis_estimator.estimate")
    builder.ExportOutput(planner.candidates_output_port(), "grasp_planner.candidates")
    builder.ExportOutput(planner.status_output_port(), "grasp_planner.status")
    return builder.Build()


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--object", default="005_tomato_soup_can", help="object library name")
    parser.add_argument(
        "--yaw", type=cli.finite_float, default=30.0, help="object yaw on the table, deg"
    )
    parser.add_argument(
        "--num_candidates", type=cli.positive_int, default=300, help="candidates to plan"
    )
    parser.add_argument(
        "--n_samples", type=cli.positive_int, default=16, help="perturbations per P(FC)"
    )
    parser.add_argument("--seed", type=cli.nonnegative_int, default=0)
    parser.add_argument("--loop_once", action="store_true", help="run once headless and exit")
    parser.add_argument(
        "--standin", action="store_true", help="geometric stand-ins for the camera and touch"
    )
    parser.add_argument(
        "--priors", action="store_true", help="fuse with the table plane and the free space"
    )
    parser.add_argument("--show_free", action="store_true", help="draw the free-space evidence")
    add_meshcat_arguments(parser)
    cli.add_debug_argument(parser)
    cli.add_standard_arguments(parser, objects)
    args = parser.parse_args(argv)
    meshcat = meshcat_from_args(args, always=True)  # fails now if the port is taken
    start_recording(meshcat, args)
    try:
        make = make_scene if args.standin else sense_scene
        scene = make(args.object, np.radians(args.yaw), rng=args.seed)
    except (ValueError, FileNotFoundError) as err:
        parser.error(f"--object: {err}")
    roles = ["object", "estimate", "visual", "contacts", "grasp_pfc", "chosen_hand"]
    roles += ["depth"] if scene.view is not None else []
    roles += ["free_space"] if args.show_free and args.priors and scene.view is not None else []
    draw_legend(meshcat, roles)

    hand = HandModel()
    cloud = make_point_cloud(scene.visual_points, scene.visual_normals)
    contacts = [
        Contact(p_W=p, n_W=n, time=0.0, source="sampled" if args.standin else "geometric")
        for p, n in zip(scene.contact_points, scene.contact_normals, strict=True)
    ]
    gpis, free = GpisParams(), None
    if args.priors and scene.table_z is not None:
        gpis = GpisParams(support_z=scene.table_z, support_contacts=True, radius_min=0.3)
    if args.priors and scene.view is not None:
        known = np.vstack([scene.visual_points, scene.contact_points])
        free = object_free_evidence(scene.view, known, scene.table_z)
    # The table is an obstacle for the hand in planning and labels (issue 11).
    table_z = scene.table_z if scene.table_z is not None else TABLE_HEIGHT
    diagram = build(
        cloud,
        contacts,
        PlannerParams(num_candidates=args.num_candidates),
        hand,
        gpis,
        free,
        support_z=table_z,
    )
    sim = Simulator(diagram)
    planner = diagram.GetSubsystemByName("grasp_planner")
    planner.set_seed(planner.GetMyMutableContextFromRoot(sim.get_mutable_context()), args.seed)
    t = time.perf_counter()
    # The estimator fits in its initialisation event; the planner, which saw no estimate then,
    # plans in its periodic update at t = 0.
    sim.AdvanceTo(1e-3)
    ctx = sim.get_context()
    estimate = diagram.GetOutputPort("gpis_estimator.estimate").Eval(ctx)
    cands = diagram.GetOutputPort("grasp_planner.candidates").Eval(ctx)
    status = diagram.GetOutputPort("grasp_planner.status").Eval(ctx)
    t_plan = time.perf_counter() - t
    print(
        f"{args.object}: GPIS {estimate.status}, planner {status}: {len(cands)} candidates "
        f"({t_plan:.1f} s)"
    )
    if not cands:
        finish_meshcat(meshcat, args)
        return 0

    gt = MeshSdf.from_mesh(scene.object_model.mesh)
    t = time.perf_counter()
    X_OT = candidate_poses(cands, "O")
    pre = candidate_preshapes(cands)
    table_O = SupportPlane.table(table_z, scene.X_WO)
    pfc = force_closure_probabilities(
        hand, gt, X_OT, args.n_samples, rng=args.seed, preshape=pre, support=table_O
    )
    t_lab = time.perf_counter() - t
    eps = np.array([c.epsilon for c in cands])
    sel = eps > 0
    print(
        f"labels: {len(cands) / t_lab:.0f} P(FC)/s; truly good {np.mean(pfc > 0.8):.0%}; "
        f"baseline (ε > 0) success {np.mean(pfc[sel] > 0.8) if sel.any() else float('nan'):.0%}"
        f" of {sel.sum()}; baseline pick (max ε) P(FC) = {pfc[np.argmax(eps)]:.2f}"
    )

    X_WO = scene.X_WO
    draw_mesh(meshcat, "/vhdrake/grasps/ground_truth", scene.mesh_W, OBJECT_YELLOW)
    draw_estimate(meshcat, "/vhdrake/grasps/gpis", estimate, color_by_variance=False)
    draw_cloud(meshcat, "/vhdrake/grasps/camera_cloud", scene.visual_points)
    if scene.view is not None:  # the depth image's points near the object, every pixel
        dense = scene.view.points_W()
        lo, hi = estimate.mesh.bounds if estimate.mesh is not None else scene.mesh_W.bounds
        near = np.all((dense > lo - 0.02) & (dense < hi + 0.02), axis=1)
        draw_cloud(meshcat, "/vhdrake/grasps/depth_points", dense[near], rgb255(DEPTH_GREY), 0.002)
    if args.show_free and free is not None:
        draw_cloud(meshcat, "/vhdrake/grasps/free_space", free[0], rgb255(FREE_CYAN), 0.004)
    draw_contacts(meshcat, "/vhdrake/grasps/touches", scene.contact_points, scene.contact_normals)
    X_WT = candidate_poses(cands, "W")
    aim = X_WT[:, :3, 3] + np.einsum("nij,j->ni", X_WT[:, :3, :3], hand.X_TG[:3, 3])
    draw_candidate_arrows(meshcat, "/vhdrake/grasps/candidates", X_WT, pfc, aim=aim)
    best = int(np.lexsort((eps, pfc))[-1])
    closed = hand.close(
        gt, X_OT[best], advance=True, max_travel=0.02, preshape=pre[best], support=table_O
    )
    draw_hand(  # green and translucent, as in apps/grasp.py: the object shows through
        meshcat,
        "/vhdrake/grasps/hand",
        hand,
        X_WO @ closed.X_OT[0],
        closed.theta[0],
        CHOSEN_GREEN,
    )
    c = scene.mesh_W.centroid
    meshcat.SetCameraPose(c + np.array([-0.35, -0.3, 0.3]), c)
    print(
        f"best candidate #{best}: {cands[best].planner}, {cands[best].preshape}, "
        f"P(FC) = {pfc[best]:.2f}, ε = {eps[best]:.3f}; Meshcat at {meshcat.web_url()}"
    )
    finish_meshcat(meshcat, args)
    return 0


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
