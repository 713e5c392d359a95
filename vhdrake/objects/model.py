"""The object model: ground-truth surface, mass properties and Drake geometry of one object.

All quantities are in the object frame O (origin at the centre of mass for library objects),
SI units. :class:`Shape` is one Drake geometry posed in O.
"""

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from vhdrake.objects import sdf_export
from vhdrake.objects.sdf_export import DEFAULT_FRICTION, DEFAULT_HYDROELASTIC_MODULUS

DEFAULT_DENSITY = 500.0  # kg/m³ (light household objects; water is 1000)


@dataclass(frozen=True)
class Shape:
    """One geometry of a model, posed in the object frame O.

    ``kind`` is a Drake shape: ``box`` (size: 3 full lengths), ``cylinder``/``capsule`` (radius,
    length along z), ``sphere`` (radius), ``ellipsoid`` (3 semi-axes), ``mesh`` or ``convex``
    (``path`` to an OBJ in O coordinates). ``X_OG`` is the 4×4 pose of the shape in O.
    """

    kind: str
    dims: tuple[float, ...] = ()
    X_OG: tuple[tuple[float, ...], ...] = tuple(map(tuple, np.eye(4)))
    path: str | None = None


def pose(p=(0.0, 0.0, 0.0)) -> tuple[tuple[float, ...], ...]:
    """4×4 pose (nested tuples) translating by ``p`` (m) without rotation, for :class:`Shape`."""
    X = np.eye(4)
    X[:3, 3] = p
    return tuple(map(tuple, X))


def frozen(a) -> np.ndarray:
    """A read-only float copy of ``a``."""
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class ObjectModel:
    """A rigid object: ground-truth surface, mass properties and Drake geometry (SI units).

    All quantities are in the object frame O (origin at the CoM for library objects).
    """

    name: str  # library name, or the file stem for user meshes
    mesh: trimesh.Trimesh  # surface in O, m; the exact visual mesh (do not modify)
    mass: float  # kg
    com: np.ndarray  # p_OScm, centre of mass in O, m, shape (3,)
    inertia: np.ndarray  # I_SScm_O, rotational inertia about the CoM, axes of O, kg·m², (3, 3)
    density: float  # kg/m³ (mass / volume)
    volume: float  # m³ (analytic for primitives, from the mesh otherwise)
    source: str  # "primitive", "ycb" or "file"
    params: Mapping[str, object]  # primitive dimensions / scale / source path
    visual: tuple[Shape, ...]  # visual geometry
    collision: tuple[Shape, ...]  # collision geometry
    T_object_source: np.ndarray  # 4×4: source coordinates (before scaling) → O
    watertight: bool  # mesh is closed and consistently oriented

    def to_sdf(
        self,
        model_name: str | None = None,
        *,
        friction: float = DEFAULT_FRICTION,
        hydroelastic_modulus: float | None = DEFAULT_HYDROELASTIC_MODULUS,
        color: tuple[float, float, float, float] | None = None,
        mesh_dir: str | Path | None = None,
    ) -> str:
        """SDFormat 1.9 model string: one link ``body`` with inertia, visual and collision.

        ``friction``: Coulomb coefficient; ``hydroelastic_modulus`` (Pa) or None for point
        contact only. Mesh files are referenced by absolute ``file://`` URIs, or relative to
        ``mesh_dir`` when given (used by :meth:`write_sdf`).
        """
        return sdf_export.sdf_string(
            self, model_name or self.name, friction, hydroelastic_modulus, color, mesh_dir
        )

    def write_sdf(self, directory: str | Path, model_name: str | None = None, **kwargs) -> Path:
        """Write a self-contained ``<model_name>.sdf`` (meshes copied beside it); returns it."""
        return sdf_export.write_sdf(self, directory, model_name, **kwargs)
