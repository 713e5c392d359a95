"""What the :class:`~vhdrake.systems.supervisors.touch_supervisor.TouchSupervisor` did and is
doing: one executed approach (:class:`TouchRecord`) and the supervisor's state
(:class:`SupervisorStatus`). Plain immutable data (W, m, s); no systems here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform

from vhdrake.core.contact import Contact
from vhdrake.exploration.visuo_haptic import TouchPlan
from vhdrake.perception.free_space import DepthView


@dataclass(frozen=True)
class TouchRecord:
    """One executed approach: its plan, the measured TCP pose X_WG when armed, the measured
    centres of the fingertips (:attr:`TouchSupervisor.fingertips`) relative to the middle one
    then (K, 3), W, m (the open fingers sag), and the contact it gave (None: a miss)."""

    plan: TouchPlan
    X_WG: RigidTransform
    tip_offsets_W: np.ndarray
    contact: Contact | None = None


@dataclass(frozen=True)
class SupervisorStatus:
    """What the supervisor is doing: ``mode`` ("look", "plan", "move", "settle", "approach",
    "retreat", "done"), the current plan, all plans so far, the misses (no contact within
    ``max_travel``, or a contact farther than ``miss_distance`` from its target), the
    targets rejected as unreachable, the touches executed (:class:`TouchRecord`, one per
    approach) and ``reason`` once done."""

    mode: str = "look"
    plan: TouchPlan | None = None
    plans: tuple[TouchPlan, ...] = ()
    touches: tuple[TouchRecord, ...] = ()
    misses: int = 0
    failed_targets: tuple[np.ndarray, ...] = ()
    unreachable: tuple[np.ndarray, ...] = ()
    reason: str = ""

    # Sequencing (internal): visual cloud, camera position and depth view, TCP waypoints,
    # mode start time, contacts before the current touch.
    visual: tuple[np.ndarray, np.ndarray] | None = None
    viewpoint: np.ndarray | None = None
    view: DepthView | None = None  # the depth image latched with the cloud, when wired
    waypoints: tuple[RigidTransform, ...] = ()
    t_mode: float = 0.0
    n_before: int = 0
    corrections: int = 0
    replans: int = 0  # planning rounds in a row whose plans all failed IK

    def __deepcopy__(self, memo):
        return self  # immutable
