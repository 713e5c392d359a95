"""The library's entry points: :func:`load` a name or mesh path, :class:`ObjectSpec`, listings.

:func:`load` dispatches to the primitives (exact Drake shapes), the YCB meshes (by full name,
id or short name) or a user mesh file (``.obj``, ``.stl``, ``.ply``).
"""

import os
from dataclasses import dataclass, field
from pathlib import Path

from vhdrake.objects.meshes import MESH_SUFFIXES, load_mesh_object, looks_like_mesh_path
from vhdrake.objects.model import DEFAULT_DENSITY, ObjectModel
from vhdrake.objects.primitives import PRIMITIVE_DEFAULTS, PRIMITIVES, load_primitive
from vhdrake.objects.validation import no_params, positive
from vhdrake.objects.ycb import resolve_ycb_name, ycb_dir, ycb_names


@dataclass(kw_only=True)
class ObjectSpec:
    """A library object by name with its options: the scenario-file form of :func:`load`.

    Loadable with ``pydrake.common.yaml.yaml_load_typed``; scalar dimensions may be given as
    numbers or one-element lists, e.g. ``{name: cylinder, params: {radius: [0.03]}}``.
    """

    name: str = "box"  # library name or mesh path, as for load()
    scale: float = 1.0  # uniform scale factor
    mass: float | None = None  # kg; None: volume × density
    density: float = DEFAULT_DENSITY  # kg/m³, used when mass is None
    params: dict[str, list[float]] = field(default_factory=dict)  # primitive dimensions, m


def list_objects(kind: str | None = None) -> list[str]:
    """Known library names: ``kind`` None (all), ``"primitive"`` or ``"ycb"``."""
    if kind not in (None, "primitive", "ycb"):
        raise ValueError(f"kind: expected None, 'primitive' or 'ycb', got {kind!r}")
    names: list[str] = []
    if kind in (None, "primitive"):
        names += list(PRIMITIVES)
    if kind in (None, "ycb"):
        names += list(ycb_names())
    return names


def load(
    name_or_path: str | os.PathLike,
    scale: float = 1.0,
    *,
    density: float = DEFAULT_DENSITY,
    mass: float | None = None,
    collision: str = "auto",
    recenter: bool = True,
    **params,
) -> ObjectModel:
    """Load a library object or a mesh file as an :class:`ObjectModel`.

    Args:
        name_or_path: primitive name, YCB name/id/short name, or a ``.obj/.stl/.ply`` path.
        scale: uniform scale (> 0) applied to the source geometry or primitive dimensions.
        density: kg/m³ (> 0), used when ``mass`` is None.
        mass: kg (> 0); overrides density (density = mass / volume).
        collision: for meshes ``"auto"`` or ``"coacd"`` (CoACD convex decomposition) or
            ``"convex_hull"``; primitives always use exact Drake shapes and ignore it.
        recenter: meshes only; False keeps the source origin (then ``com`` is non-zero).
        **params: primitive dimensions in metres (see :data:`PRIMITIVE_DEFAULTS`).

    Raises:
        ValueError: unknown name (the message lists what exists), bad scale/density/mass/params.
        FileNotFoundError: a mesh path that does not exist.
    """
    scale = positive("scale", scale)
    density = positive("density", density)
    if mass is not None:
        mass = positive("mass", mass)
    if collision not in ("auto", "coacd", "convex_hull"):
        raise ValueError(f"collision: expected 'auto', 'coacd' or 'convex_hull', got {collision!r}")
    if isinstance(name_or_path, os.PathLike) or looks_like_mesh_path(str(name_or_path)):
        no_params(params, "a mesh file")
        path = Path(name_or_path).expanduser()
        if not path.is_file():
            raise FileNotFoundError(f"mesh file not found: {str(path)!r}")
        if path.suffix.lower() not in MESH_SUFFIXES:
            raise ValueError(
                f"name_or_path: unsupported mesh format {path.suffix!r} for {str(path)!r}; "
                f"expected one of {MESH_SUFFIXES}"
            )
        return load_mesh_object("file", path.stem, path, scale, density, mass, collision, recenter)
    if not isinstance(name_or_path, str):
        raise ValueError(f"name_or_path: expected a name or a path, got {name_or_path!r}")
    name = name_or_path.strip().lower()
    if name in PRIMITIVE_DEFAULTS:  # exact Drake shapes whatever ``collision`` says
        return load_primitive(name, scale, density, mass, params)
    no_params(params, "a YCB object")
    ycb = resolve_ycb_name(name)
    return load_mesh_object(
        "ycb", ycb, ycb_dir() / f"{ycb}.stl", scale, density, mass, collision, recenter
    )


def load_spec(spec: ObjectSpec, **kwargs) -> ObjectModel:
    """Load an :class:`ObjectSpec` (extra keyword arguments go to :func:`load`)."""
    return load(
        spec.name, spec.scale, density=spec.density, mass=spec.mass, **dict(spec.params), **kwargs
    )


def write_library_models(directory: str | Path) -> list[Path]:
    """Write every primitive with default dimensions as a self-contained SDF into ``directory``
    (the repository keeps them in ``models/objects/primitives``, loadable as
    ``package://vhdrake/objects/primitives/<name>.sdf``)."""
    return [load(kind).write_sdf(directory) for kind in PRIMITIVES]
