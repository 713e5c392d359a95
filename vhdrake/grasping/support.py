"""The support surface (the table top) as an obstacle for the kinematic hand.

A grasp whose hand reaches into the table fails on the robot: the hand stops on the table,
or the arm pushes the object away. :class:`SupportPlane` is the half-space below a plane,
given in the frame of the mesh the hand closes on (W when planning on a world-frame mesh, the
object frame O when labelling): ``height(p) = n · p + d`` is the signed height of ``p`` above
the plane (m; n is the unit normal pointing out of the support, up). The hand model
(:class:`~vhdrake.grasping.hand.HandModel`) backs open hands out of it (palm box, wrist,
open digits) and stops digits on it; a digit that meets it with a
distal segment slides along it and closes on (a contact on the table is a constraint, no
object contact and no failure; only a hand that would have to enter it fails).

Public API: :class:`SupportPlane`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SupportPlane:
    """Half-space below the plane ``n · p + d = 0`` (``normal`` n unit, up; ``offset`` d, m)."""

    normal: np.ndarray
    offset: float

    def __post_init__(self):
        n = np.asarray(self.normal, dtype=float).reshape(-1)
        if n.shape != (3,) or not np.all(np.isfinite(n)) or np.linalg.norm(n) < 1e-9:
            raise ValueError(f"normal: expected a finite non-zero 3-vector, got {self.normal!r}")
        if not np.isfinite(self.offset):
            raise ValueError(f"offset: expected a finite length in m, got {self.offset!r}")
        norm = float(np.linalg.norm(n))
        object.__setattr__(self, "normal", n / norm)
        object.__setattr__(self, "offset", float(self.offset) / norm)

    @classmethod
    def table(cls, top_z: float, X_WF=None) -> SupportPlane:
        """The horizontal table top at height ``top_z`` (m, W), expressed in frame F with pose
        ``X_WF`` (4, 4) in W (default: W itself)."""
        plane = cls(np.array([0.0, 0.0, 1.0]), -float(top_z))
        return plane if X_WF is None else plane.in_frame(X_WF)

    def in_frame(self, X_WF) -> SupportPlane:
        """This plane (given in W) expressed in frame F, whose pose in W is ``X_WF`` (4, 4)."""
        X = np.asarray(X_WF, dtype=float)
        if X.shape != (4, 4) or not np.all(np.isfinite(X)):
            raise ValueError(f"X_WF: expected a finite (4, 4) pose, got shape {X.shape}")
        R, p = X[:3, :3], X[:3, 3]
        # n · (R q + p) + d = (Rᵀ n) · q + (n · p + d)
        return SupportPlane(R.T @ self.normal, float(self.normal @ p + self.offset))

    def height(self, points) -> np.ndarray:
        """Signed heights (...,) of points (..., 3) above the plane, m."""
        return np.asarray(points, dtype=float) @ self.normal + self.offset
