"""Procedural primitives: dimensions, analytic mass properties, tessellation, exact collision.

Dimensions in metres (:data:`PRIMITIVE_DEFAULTS`): ``box(size)``, ``cylinder(radius, length)``,
``sphere(radius)``, ``ellipsoid(radii)``, ``capsule(radius, length)`` (``length`` = cylindrical
part, as in Drake), ``bottle(radius, height, neck_radius, neck_length, shoulder_length)``
(revolved about z) and ``l_profile(leg_y, leg_z, thickness, length)`` (an angle profile extruded
along x, one flange flat on z = min, one upright). Visual and collision geometry are Drake's
exact shapes (bottle: two cylinders and convex frusta for the shoulder; L-profile: two boxes);
``mesh`` is a fine tessellation (deviation < 0.1 mm at default sizes); mass and inertia are
analytic. Bottle and L-profile meshes are written into the cache (``prim-v2/``).
"""

import math
from pathlib import Path

import numpy as np
import trimesh

from vhdrake.objects import cache
from vhdrake.objects.meshes import mass_frame
from vhdrake.objects.model import ObjectModel, Shape, frozen, pose
from vhdrake.objects.validation import scalar, vector

PRIMITIVE_DEFAULTS: dict[str, dict[str, object]] = {
    "box": {"size": (0.06, 0.08, 0.12)},
    "cylinder": {"radius": 0.035, "length": 0.12},
    "sphere": {"radius": 0.04},
    "ellipsoid": {"radii": (0.05, 0.035, 0.03)},
    "capsule": {"radius": 0.025, "length": 0.10},
    "bottle": {
        "radius": 0.035,
        "height": 0.20,
        "neck_radius": 0.013,
        "neck_length": 0.05,
        "shoulder_length": 0.04,
    },
    "l_profile": {"leg_y": 0.04, "leg_z": 0.04, "thickness": 0.006, "length": 0.20},
}
PRIMITIVES = tuple(PRIMITIVE_DEFAULTS)


def primitive_dims(kind: str, scale: float, params: dict) -> dict:
    """Checked, scaled dimensions (m) of primitive ``kind``: ``params`` over the defaults."""
    defaults = PRIMITIVE_DEFAULTS[kind]
    unknown = sorted(set(params) - set(defaults))
    if unknown:
        raise ValueError(
            f"{unknown}: unknown parameter(s) for {kind!r}; expected some of {sorted(defaults)}"
        )
    dims = {}
    for key, default in defaults.items():
        value = params.get(key, default)
        if isinstance(default, tuple):
            dims[key] = vector(kind, key, value, len(default), scale)
        else:
            dims[key] = scalar(kind, key, value, scale)
    if kind == "bottle":
        if dims["neck_radius"] >= dims["radius"]:
            raise ValueError("neck_radius: bottle expects neck_radius < radius")
        if dims["neck_length"] + dims["shoulder_length"] >= dims["height"]:
            raise ValueError("height: bottle expects height > neck_length + shoulder_length")
    if kind == "l_profile" and dims["thickness"] >= min(dims["leg_y"], dims["leg_z"]):
        raise ValueError("thickness: l_profile expects thickness < leg_y and < leg_z")
    return dims


def _solid_inertia(kind: str, d: dict) -> tuple[float, np.ndarray]:
    """(volume m³, unit-density inertia about the centre kg·m² per kg/m³) of exact primitives."""
    if kind == "box":
        x, y, z = d["size"]
        v = x * y * z
        return v, v / 12.0 * np.diag([y * y + z * z, x * x + z * z, x * x + y * y])
    if kind == "sphere":
        r = d["radius"]
        v = 4.0 / 3.0 * math.pi * r**3
        return v, 0.4 * v * r * r * np.eye(3)
    if kind == "ellipsoid":
        a, b, c = d["radii"]
        v = 4.0 / 3.0 * math.pi * a * b * c
        return v, 0.2 * v * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    if kind == "cylinder":
        r, h = d["radius"], d["length"]
        v = math.pi * r * r * h
        ixx = v * (3 * r * r + h * h) / 12.0
        return v, np.diag([ixx, ixx, 0.5 * v * r * r])
    if kind == "capsule":
        r, h = d["radius"], d["length"]
        vc, vs = math.pi * r * r * h, 4.0 / 3.0 * math.pi * r**3
        ixx = vc * (3 * r * r + h * h) / 12.0 + vs * (0.4 * r * r + h * h / 4.0 + 3.0 * h * r / 8.0)
        return vc + vs, np.diag([ixx, ixx, 0.5 * vc * r * r + 0.4 * vs * r * r])
    raise AssertionError(kind)


def _bottle_profile(d: dict, n_shoulder: int = 8) -> np.ndarray:
    """(radius, z) profile from the bottom centre to the top centre, bottom at z = 0."""
    r, h, rn = d["radius"], d["height"], d["neck_radius"]
    z_body = h - d["neck_length"] - d["shoulder_length"]
    t = np.linspace(0.0, 1.0, n_shoulder + 1)
    shoulder = np.column_stack(
        [rn + (r - rn) * 0.5 * (1 + np.cos(math.pi * t)), z_body + t * d["shoulder_length"]]
    )
    return np.vstack([[0.0, 0.0], [r, 0.0], shoulder, [rn, h], [0.0, h]])


def l_profile_mesh(d: dict) -> trimesh.Trimesh:
    """Closed, outward-oriented mesh of the L-profile with dimensions ``d`` (m), corner at the
    origin, extruded from x = -length/2 to +length/2."""
    a, b, t, length = d["leg_y"], d["leg_z"], d["thickness"], d["length"]
    section = np.array([[0, 0], [a, 0], [a, t], [t, t], [t, b], [0, b]], dtype=float)  # (y, z)
    n = len(section)
    x = 0.5 * length
    verts = np.vstack(
        [np.column_stack([np.full(n, -x), section]), np.column_stack([np.full(n, x), section])]
    )
    fan = [(0, i, i + 1) for i in range(1, n - 1)]  # vertex 0 (outer corner) sees all others
    faces = [(c, bb, aa) for aa, bb, c in fan]  # cap at −x, facing −x
    faces += [(aa + n, bb + n, c + n) for aa, bb, c in fan]  # cap at +x
    for i in range(n):
        j = (i + 1) % n
        faces += [(i, j, j + n), (i, j + n, i + n)]
    mesh = trimesh.Trimesh(verts, np.array(faces), process=True)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def load_primitive(kind: str, scale: float, density: float, mass, params) -> ObjectModel:
    """ObjectModel of primitive ``kind``; arguments as for :func:`vhdrake.objects.load`,
    ``scale``/``density``/``mass`` already checked."""
    d = primitive_dims(kind, scale, params)
    visual: tuple[Shape, ...]
    collision: tuple[Shape, ...]
    T = np.eye(4)
    if kind in ("box", "sphere", "ellipsoid", "cylinder", "capsule"):
        volume, unit_inertia = _solid_inertia(kind, d)
        com = np.zeros(3)
        dims = {
            "box": lambda: d["size"],
            "sphere": lambda: (d["radius"],),
            "ellipsoid": lambda: d["radii"],
            "cylinder": lambda: (d["radius"], d["length"]),
            "capsule": lambda: (d["radius"], d["length"]),
        }[kind]()
        visual = collision = (Shape(kind, tuple(dims)),)
        mesh = _tessellate(kind, d)
    else:
        key = f"{kind}-{cache.digest(kind, d)}"
        folder = cache.cache_dir() / f"prim-{cache.CACHE_VERSION}" / key
        visual_path = folder / "visual.obj"
        if kind == "bottle":
            profile = _bottle_profile(d)
            source = trimesh.creation.revolve(profile, sections=96)
        else:
            source = l_profile_mesh(d)
        _, com_src, _ = mass_frame(source)
        T[:3, 3] = -com_src
        if not visual_path.is_file():  # deterministic, cheap and atomic: no lock needed
            cache.atomic_write(visual_path, cache.obj_bytes(source.copy().apply_transform(T)))
        mesh = cache.read_obj(visual_path)
        volume, com, unit_inertia = mass_frame(mesh)
        visual = (Shape("mesh", path=str(visual_path)),)
        if kind == "bottle":
            collision = _bottle_collision(d, profile, -com_src, folder)
        else:
            a, b, t, length = d["leg_y"], d["leg_z"], d["thickness"], d["length"]
            collision = (
                Shape("box", (length, a, t), pose(np.array([0, a / 2, t / 2]) - com_src)),
                Shape("box", (length, t, b - t), pose(np.array([0, t / 2, (b + t) / 2]) - com_src)),
            )
    if mass is not None:
        density = mass / volume
    return ObjectModel(
        name=kind,
        mesh=mesh,
        mass=density * volume,
        com=frozen(com),
        inertia=frozen(density * unit_inertia),
        density=density,
        volume=volume,
        source="primitive",
        params={k: v for k, v in d.items()},
        visual=visual,
        collision=collision,
        T_object_source=frozen(T),
        watertight=bool(mesh.is_watertight),
    )


def _tessellate(kind: str, d: dict) -> trimesh.Trimesh:
    if kind == "box":
        return trimesh.creation.box(extents=d["size"])
    if kind == "sphere":
        return trimesh.creation.icosphere(subdivisions=5, radius=d["radius"])
    if kind == "ellipsoid":
        mesh = trimesh.creation.icosphere(subdivisions=5, radius=1.0)
        mesh.apply_scale(d["radii"])
        return mesh
    if kind == "cylinder":
        return trimesh.creation.cylinder(radius=d["radius"], height=d["length"], sections=256)
    if kind == "capsule":
        return trimesh.creation.capsule(height=d["length"], radius=d["radius"], count=[128, 64])
    raise AssertionError(kind)


def _bottle_collision(d, profile, offset, folder: Path) -> tuple[Shape, ...]:
    """Exact convex pieces of the revolved bottle: body and neck cylinders, shoulder frusta."""
    r, rn = d["radius"], d["neck_radius"]
    z_body = d["height"] - d["neck_length"] - d["shoulder_length"]
    z_neck = z_body + d["shoulder_length"]
    shapes = [
        Shape("cylinder", (r, z_body), pose(offset + [0, 0, z_body / 2])),
        Shape(
            "cylinder", (rn, d["neck_length"]), pose(offset + [0, 0, (z_neck + d["height"]) / 2])
        ),
    ]
    shoulder = profile[2:-2]  # the (radius, z) samples from the body top to the neck bottom
    for i in range(len(shoulder) - 1):
        (r0, z0), (r1, z1) = shoulder[i], shoulder[i + 1]
        ring = np.linspace(0, 2 * math.pi, 48, endpoint=False)
        pts = np.vstack(
            [
                np.column_stack([r0 * np.cos(ring), r0 * np.sin(ring), np.full(48, z0)]),
                np.column_stack([r1 * np.cos(ring), r1 * np.sin(ring), np.full(48, z1)]),
            ]
        )
        piece = trimesh.convex.convex_hull(pts + offset)
        path = folder / f"shoulder_{i:03d}.obj"
        if not path.is_file():
            cache.atomic_write(path, cache.obj_bytes(piece))
        shapes.append(Shape("convex", path=str(path)))
    return tuple(shapes)
