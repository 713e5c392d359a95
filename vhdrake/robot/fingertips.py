"""The open right hand's fingertips of the ARMAR-6 model, as spheres for touch planning.

The touching part is the tip of the open middle finger (the longest finger: it leads the
others by ≥ 12 mm when the fingers point along the approach), modelled as a sphere of the
finger capsule's radius (:func:`middle_fingertip`). The other fingertips move with it and may
touch first (e.g. the index on an edge next to a face touched obliquely): :func:`open_fingertips`
and :func:`hand_spheres` give them all as spheres for the geometric version of a planned touch
(:func:`~vhdrake.exploration.geometric_touch.sweep_spheres` from the plan's start at the
pre-touch orientation).

Frames: W world, G the ``right_tcp`` frame (x along the fingers, z out of the palm face), B a
fingertip's body frame. Lengths in m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Capsule
from pydrake.math import RotationMatrix
from pydrake.multibody.plant import MultibodyPlant

from vhdrake.robot import armar6 as A

FINGERTIP_BODY = "HandR_Middle3_link"
FINGERTIP_BODIES = tuple(f"HandR_{f}3_link" for f in A.FINGER_NAMES) + ("HandR_Thumb2_link",)


@dataclass(frozen=True)
class TouchingPart:
    """The hand's touching part as a sphere: centre ``p_GT`` (3,) in the TCP frame G (m) with
    the fingers open (kinematically), the same centre ``p_BT`` in the frame of the plant body
    named ``body``, and ``radius`` (m)."""

    p_GT: np.ndarray
    radius: float
    body: str
    p_BT: np.ndarray


def open_fingertips(plant: MultibodyPlant, scene_graph, bodies=FINGERTIP_BODIES) -> list:
    """The open right hand's fingertips of ``plant`` (its ``scene_graph`` holds the geometry),
    one :class:`TouchingPart` per body of ``bodies`` (default: index, middle, ring and pinky
    distal segments, thumb distal segment): the centre of the collision capsule's end cap
    farther from the body's origin (its joint), with the capsule's radius, fingers open."""
    inspector = scene_graph.model_inspector()
    ctx = plant.CreateDefaultContext()
    for name in A.finger_joint_names("right") + A.thumb_joint_names("right"):
        plant.GetJointByName(name).set_angle(ctx, 0.0)
    X_GW = plant.GetFrameByName("right_tcp").CalcPoseInWorld(ctx).inverse()
    parts = []
    for name in bodies:
        body = plant.GetBodyByName(name)
        capsules = [
            (inspector.GetShape(g), inspector.GetPoseInFrame(g))
            for g in plant.GetCollisionGeometriesForBody(body)
            if isinstance(inspector.GetShape(g), Capsule)
        ]
        if len(capsules) != 1:
            raise ValueError(f"{name}: expected one collision capsule, got {len(capsules)}")
        shape, X_BS = capsules[0]
        ends = [X_BS.multiply([0.0, 0.0, s * shape.length() / 2]) for s in (1.0, -1.0)]
        p_BT = max(ends, key=np.linalg.norm)  # capsule axis is its z
        p_WT = body.body_frame().CalcPoseInWorld(ctx).multiply(p_BT)
        parts.append(TouchingPart(X_GW.multiply(p_WT), float(shape.radius()), name, p_BT))
    return parts


def middle_fingertip(plant: MultibodyPlant, scene_graph) -> TouchingPart:
    """The open middle fingertip (:func:`open_fingertips`): the planned touching part."""
    return open_fingertips(plant, scene_graph, (FINGERTIP_BODY,))[0]


def hand_spheres(tips, part: TouchingPart, R_WG) -> tuple[np.ndarray, np.ndarray]:
    """The fingertips ``tips`` (TouchingParts) as spheres for
    :func:`~vhdrake.exploration.geometric_touch.sweep_spheres` swept with ``part``'s centre,
    the TCP frame at orientation ``R_WG``: centres relative to ``part``'s (K, 3), W, m, and
    radii (K,), m."""
    R = np.asarray(R_WG.matrix() if isinstance(R_WG, RotationMatrix) else R_WG, dtype=float)
    offsets = np.array([R @ (t.p_GT - part.p_GT) for t in tips]).reshape(-1, 3)
    return offsets, np.array([t.radius for t in tips])


def touch_frame_rotation(R_WG) -> np.ndarray:
    """R_WF (3, 3) of the touching part as
    :func:`~vhdrake.exploration.visuo_haptic.plan_touch` wants it: +z away from the touching
    side, i.e. against the fingers (−x of the TCP frame G)."""
    R = np.asarray(R_WG.matrix() if isinstance(R_WG, RotationMatrix) else R_WG, dtype=float)
    return np.column_stack([R[:, 2], R[:, 1], -R[:, 0]])
