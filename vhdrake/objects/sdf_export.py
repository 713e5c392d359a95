"""SDFormat export of an object model: one link ``body`` with inertia, visual and collision.

Used by :meth:`~vhdrake.objects.model.ObjectModel.to_sdf` / ``write_sdf``. Collision geometry
gets Coulomb friction and, unless ``hydroelastic_modulus`` is None, compliant-hydroelastic
properties (Drake's ``drake:`` SDFormat extensions). The functions take an ``ObjectModel`` and
its ``Shape``s by their attributes (``name``, ``mass``, ``com``, ``inertia``, ``visual``,
``collision``; ``kind``, ``dims``, ``X_OG``, ``path``).
"""

import hashlib
from pathlib import Path

import numpy as np

from vhdrake.objects import cache
from vhdrake.objects.validation import positive, sanitize

DEFAULT_FRICTION = 0.7  # Coulomb coefficient (static = dynamic) written into the SDF
DEFAULT_HYDROELASTIC_MODULUS = 5e6  # Pa, compliant hydroelastic modulus of object geometry
OBJECT_BODY_NAME = "body"  # the single link of every generated object model


def relative_mesh_name(path: str) -> str:
    """File name of a mesh in a self-contained model folder (CoACD pieces keep their folder)."""
    p = Path(path)
    return f"{p.parent.name}_{p.name}" if p.parent.name.startswith("collision") else p.name


def write_sdf(obj, directory: str | Path, model_name: str | None = None, **kwargs) -> Path:
    """Write a self-contained ``<model_name>.sdf`` for ``obj`` (an ObjectModel) into
    ``directory``, its meshes copied into ``<model_name>_meshes/`` beside it; returns the SDF."""
    model_name = sanitize(model_name or obj.name)
    directory = Path(directory)
    mesh_dir = directory / f"{model_name}_meshes"
    paths = {s.path for s in obj.visual + obj.collision if s.path}
    for p in sorted(paths):
        rel = relative_mesh_name(p)
        dest = mesh_dir / rel
        if not dest.exists() or dest.read_bytes() != Path(p).read_bytes():
            cache.atomic_write(dest, Path(p).read_bytes())
    sdf = obj.to_sdf(model_name, mesh_dir=mesh_dir.name, **kwargs)
    out = directory / f"{model_name}.sdf"
    cache.atomic_write(out, sdf.encode())
    return out


def _fmt(values) -> str:
    return " ".join(f"{float(v) if abs(float(v)) > 1e-12 else 0.0:.9g}" for v in values)


def _pose_xml(X_OG) -> str:
    from scipy.spatial.transform import Rotation

    X = np.asarray(X_OG, dtype=float)
    rpy = Rotation.from_matrix(X[:3, :3]).as_euler("xyz")
    return f"<pose>{_fmt(X[:3, 3])} {_fmt(rpy)}</pose>"


def _geometry_xml(shape, mesh_dir) -> str:
    if shape.kind == "box":
        return f"<box><size>{_fmt(shape.dims)}</size></box>"
    if shape.kind == "sphere":
        return f"<sphere><radius>{shape.dims[0]:.9g}</radius></sphere>"
    if shape.kind == "ellipsoid":
        return f"<ellipsoid><radii>{_fmt(shape.dims)}</radii></ellipsoid>"
    if shape.kind in ("cylinder", "capsule"):
        r, length = shape.dims
        return f"<{shape.kind}><radius>{r:.9g}</radius><length>{length:.9g}</length></{shape.kind}>"
    if shape.kind in ("mesh", "convex"):
        if mesh_dir is None:
            uri = Path(shape.path).resolve().as_uri()
        else:
            uri = f"{Path(mesh_dir).as_posix()}/{relative_mesh_name(shape.path)}"
        convex = "<drake:declare_convex/>" if shape.kind == "convex" else ""
        return f"<mesh><uri>{uri}</uri>{convex}</mesh>"
    raise ValueError(f"shape.kind: unknown shape {shape.kind!r}")


def _resolution_hint(shape) -> float | None:
    if shape.kind in ("sphere", "cylinder", "capsule", "ellipsoid"):
        size = min(shape.dims[:1] if shape.kind != "ellipsoid" else shape.dims)
        return max(0.25 * size, 1e-3)
    return None


def _color_for(name: str) -> tuple[float, float, float, float]:
    h = int(hashlib.sha1(name.encode()).hexdigest()[:6], 16)
    rgb = [0.35 + 0.55 * ((h >> s) & 0xFF) / 255.0 for s in (0, 8, 16)]
    return (*rgb, 1.0)


def sdf_string(obj, model_name, friction, modulus, color, mesh_dir) -> str:
    """SDFormat 1.9 model string of ``obj`` (an ObjectModel); arguments as for ``to_sdf``."""
    friction = positive("friction", friction)
    if modulus is not None:
        modulus = positive("hydroelastic_modulus", modulus)
    model_name = sanitize(model_name)
    I = obj.inertia
    rgba = _fmt(color if color is not None else _color_for(obj.name))
    lines = [
        '<?xml version="1.0"?>',
        '<sdf version="1.9" xmlns:drake="http://drake.mit.edu">',
        f'<model name="{model_name}">',
        f'  <link name="{OBJECT_BODY_NAME}">',
        "    <inertial>",
        f"      <pose>{_fmt(obj.com)} 0 0 0</pose>",
        f"      <mass>{obj.mass:.9g}</mass>",
        "      <inertia>"
        f"<ixx>{_fmt([I[0, 0]])}</ixx><ixy>{_fmt([I[0, 1]])}</ixy><ixz>{_fmt([I[0, 2]])}</ixz>"
        f"<iyy>{_fmt([I[1, 1]])}</iyy><iyz>{_fmt([I[1, 2]])}</iyz><izz>{_fmt([I[2, 2]])}</izz>"
        "</inertia>",
        "    </inertial>",
    ]
    for i, shape in enumerate(obj.visual):
        lines += [
            f'    <visual name="visual_{i}">',
            f"      {_pose_xml(shape.X_OG)}",
            f"      <geometry>{_geometry_xml(shape, mesh_dir)}</geometry>",
            f"      <material><diffuse>{rgba}</diffuse></material>",
            "    </visual>",
        ]
    for i, shape in enumerate(obj.collision):
        props = [
            f"<drake:mu_dynamic>{friction:.9g}</drake:mu_dynamic>",
            f"<drake:mu_static>{friction:.9g}</drake:mu_static>",
        ]
        if modulus is not None:
            props += [
                "<drake:compliant_hydroelastic/>",
                f"<drake:hydroelastic_modulus>{modulus:.9g}</drake:hydroelastic_modulus>",
            ]
            hint = _resolution_hint(shape)
            if hint is not None:
                props.append(f"<drake:mesh_resolution_hint>{hint:.9g}</drake:mesh_resolution_hint>")
        lines += [
            f'    <collision name="collision_{i}">',
            f"      {_pose_xml(shape.X_OG)}",
            f"      <geometry>{_geometry_xml(shape, mesh_dir)}</geometry>",
            f"      <drake:proximity_properties>{''.join(props)}</drake:proximity_properties>",
            "    </collision>",
        ]
    lines += ["  </link>", "</model>", "</sdf>", ""]
    return "\n".join(lines)
