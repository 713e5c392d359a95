"""The ground-truth verdict of a grasp on the station: was the object lifted and held?

Shared by the whole pipeline (:mod:`vhdrake.station.grasp_pipeline`) and the execution of a
given grasp (:mod:`vhdrake.station.grasp_execution`). Heights in m above the table top (W);
every function takes the root context of the diagram the station is in.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Context

from vhdrake.robot.hand_contact import HAND_PREFIX, hand_bodies
from vhdrake.station.build import VhStation

LIFT_HEIGHT = 0.05  # m: "lifted" = the object's lowest point this far above the table
MAX_SINK = 0.01  # m: how far the object may sink relative to the hand during the hold
PUSHED = 0.02  # m: moved this far before the closing = "pushed" (a failure mode)
SLIP_RISE = 0.02  # m: rose this far with the hand but not lifted = "slipped"


def judge_lift(
    lowest_above_table: float, sink_during_hold: float, in_contact: bool
) -> tuple[bool, str]:
    """The ground-truth verdict of one grasp: lifted when the object's lowest point is at
    least :data:`LIFT_HEIGHT` m above the table, it moved with the hand during the hold (sank
    less than :data:`MAX_SINK` m relative to it) and the hand still touches it."""
    if lowest_above_table < LIFT_HEIGHT:
        return False, f"object {100 * lowest_above_table:.1f} cm above the table"
    if sink_during_hold > MAX_SINK:
        return False, f"object slipped {100 * sink_during_hold:.1f} cm during the hold"
    if not in_contact:
        return False, "no hand contact"
    return True, f"lifted {100 * lowest_above_table:.1f} cm"


def object_position(station: VhStation, context: Context) -> np.ndarray:
    """The object body's origin in W (3,), m; ``context`` is the root context."""
    plant = station.plant()
    pctx = plant.GetMyContextFromRoot(context)
    return plant.EvalBodyPoseInWorld(pctx, station.info.object_body).translation().copy()


def object_heights(station: VhStation, context: Context) -> tuple[float, float]:
    """(the object's lowest point above the table, its origin's height minus the TCP's), m."""
    plant = station.plant()
    pctx = plant.GetMyContextFromRoot(context)
    X_WO = plant.EvalBodyPoseInWorld(pctx, station.info.object_body).GetAsMatrix4()
    vertices = station.info.object_model.mesh.vertices
    lowest = float(np.min(vertices @ X_WO[:3, :3].T[:, 2] + X_WO[2, 3]))
    z_tcp = station.info.tcp_frame.CalcPoseInWorld(pctx).translation()[2]
    return lowest - station.info.scenario.table.top_height, float(X_WO[2, 3] - z_tcp)


def hand_object_contacts(station: VhStation, context: Context) -> dict[str, float]:
    """The right hand's links in contact with the object: link → magnitude of the contact
    force on it, N (point and hydroelastic contacts summed). Links are named as the planning
    hand's contact slots (:class:`~vhdrake.grasping.hand.HandModel`): ``"index1"`` …
    ``"thumb2"``, and ``"palm"``."""
    plant = station.plant()
    results = station.GetOutputPort("plant.contact_results").Eval(
        station.GetMyContextFromRoot(context)
    )
    obj = int(station.info.object_body.index())
    hand = {
        int(b): _slot_name(plant.get_body(b).name())
        for b in hand_bodies(plant, station.info.robot_instance)
    }
    forces: dict[str, float] = {}

    def add(bodies, force):
        if obj in bodies:
            for b in bodies & hand.keys():
                forces[hand[b]] = forces.get(hand[b], 0.0) + float(np.linalg.norm(force))

    for k in range(results.num_point_pair_contacts()):
        info = results.point_pair_contact_info(k)
        add({int(info.bodyA_index()), int(info.bodyB_index())}, info.contact_force())
    inspector = station.scene_graph().model_inspector()
    for k in range(results.num_hydroelastic_contacts()):
        info = results.hydroelastic_contact_info(k)
        s = info.contact_surface()
        bodies = {
            int(plant.GetBodyFromFrameId(inspector.GetFrameId(g)).index())
            for g in (s.id_M(), s.id_N())
        }
        add(bodies, info.F_Ac_W().translational())
    return dict(sorted(forces.items()))


def _slot_name(body: str) -> str:
    """``"HandR_Index3_link"`` → ``"index3"``, ``"HandR_palm"`` → ``"palm"``."""
    return body.removeprefix(HAND_PREFIX).removesuffix("_link").lower()


def hand_touches_object(station: VhStation, context: Context) -> bool:
    """Whether a body of the right hand is in contact with the object (point or
    hydroelastic contact)."""
    return bool(hand_object_contacts(station, context))
