"""Compliant hand pads: the right hand's collision geometry as compliant-hydroelastic solids.

``armar6.sdf`` gives the hand rigid capsules (digits) and a box (palm) that meet an object in
point contacts: one point per digit, whose stiffness SAP softens for the 5–40 g links and
whose normal flips when a capsule passes an edge. The real hand's digits wear soft pads;
modelled as compliant hydroelastic geometry, a digit presses on an object over a patch, with
a pressure field that grows with the penetration (Drake's hydroelastic contact), so the
contact resists rolling and twisting and does not jump across edges. The friction
coefficients the geometry already has are kept.
"""

from __future__ import annotations

from pydrake.geometry import (
    AddCompliantHydroelasticProperties,
    ProximityProperties,
    RoleAssign,
    SceneGraph,
)
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, ModelInstanceIndex

# the station's hand–object contact models (HandConfig.contact): the model's rigid geometry,
# or compliant pads (make_hand_compliant)
HAND_CONTACTS = ("point", "hydroelastic")
HAND_PREFIX = "HandR_"  # bodies of the right hand (palm and digit segments)


def hand_bodies(plant: MultibodyPlant, robot: ModelInstanceIndex) -> list[BodyIndex]:
    """``robot``'s right-hand bodies (palm and digit segments, named ``HAND_PREFIX``…)."""
    return [
        b for b in plant.GetBodyIndices(robot) if plant.get_body(b).name().startswith(HAND_PREFIX)
    ]


def make_hand_compliant(
    plant: MultibodyPlant,
    scene_graph: SceneGraph,
    robot: ModelInstanceIndex,
    modulus: float,
    resolution_hint: float,
) -> int:
    """Gives every collision geometry of ``robot``'s right-hand bodies compliant-hydroelastic
    properties: ``modulus`` (Pa, the pads' hydroelastic modulus) and ``resolution_hint`` (m,
    edge length of the capsules' tetrahedral meshes). Call before ``plant.Finalize()``.
    Returns the number of geometries changed."""
    if not modulus > 0:
        raise ValueError(f"modulus: expected > 0 Pa, got {modulus!r}")
    if not resolution_hint > 0:
        raise ValueError(f"resolution_hint: expected > 0 m, got {resolution_hint!r}")
    inspector = scene_graph.model_inspector()
    changed = 0
    for index in hand_bodies(plant, robot):
        body = plant.get_body(index)
        for geometry in plant.GetCollisionGeometriesForBody(body):
            props = ProximityProperties(inspector.GetProximityProperties(geometry))
            AddCompliantHydroelasticProperties(resolution_hint, modulus, props)
            scene_graph.AssignRole(plant.get_source_id(), geometry, props, RoleAssign.kReplace)
            changed += 1
    if changed == 0:
        raise ValueError(f"robot: no collision geometry on bodies named {HAND_PREFIX}*")
    return changed
