"""The oriented contact: the unit of tactile information every stage exchanges."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, kw_only=True)
class Contact:
    """One touch of the object's surface.

    Fields:
        p_W: contact position in the world frame W, m, shape (3,).
        n_W: unit outward surface normal in W (pointing away from the object), shape (3,).
        time: simulation time of the touch, s.
        source: what sensed it (``"fingertip"``, ``"wrist_ft"``, ``"sampled"``, ...).
    """

    p_W: np.ndarray
    n_W: np.ndarray
    time: float = 0.0
    source: str = field(default="fingertip")

    def __post_init__(self):
        p = np.asarray(self.p_W, dtype=np.float64).reshape(-1)
        n = np.asarray(self.n_W, dtype=np.float64).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"Contact.p_W: expected 3 finite numbers, got {self.p_W!r}")
        if n.shape != (3,) or not np.all(np.isfinite(n)) or np.linalg.norm(n) < 1e-9:
            raise ValueError(f"Contact.n_W: expected a finite non-zero 3-vector, got {self.n_W!r}")
        if not np.isfinite(self.time):
            raise ValueError(f"Contact.time: expected a finite time in s, got {self.time!r}")
        p.flags.writeable = False
        n = n / np.linalg.norm(n)
        n.flags.writeable = False
        object.__setattr__(self, "p_W", p)
        object.__setattr__(self, "n_W", n)

    def same_as(self, other: Contact) -> bool:
        """Exact equality of position, normal, time and source."""
        return (
            self.time == other.time
            and self.source == other.source
            and np.array_equal(self.p_W, other.p_W)
            and np.array_equal(self.n_W, other.n_W)
        )


def contacts_to_arrays(contacts) -> tuple[np.ndarray, np.ndarray]:
    """Stack contacts into positions (N, 3) and outward normals (N, 3), both in W."""
    contacts = list(contacts)
    for i, c in enumerate(contacts):
        if not isinstance(c, Contact):
            raise ValueError(f"contacts[{i}]: expected a Contact, got {type(c).__name__}")
    if not contacts:
        return np.empty((0, 3)), np.empty((0, 3))
    return np.array([c.p_W for c in contacts]), np.array([c.n_W for c in contacts])
