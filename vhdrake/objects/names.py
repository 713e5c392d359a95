"""Object names as a user types them on a benchmark's command line, resolved to load names.

:func:`resolve_object_names` accepts library names (primitives; YCB full names, ids or short
names), mesh files (``.obj``/``.stl``/``.ply``; kept as absolute paths, which :func:`load
<vhdrake.objects.registry.load>` takes) and the set names of :data:`OBJECT_SETS`.
"""

from pathlib import Path

from vhdrake.objects.meshes import MESH_SUFFIXES, looks_like_mesh_path
from vhdrake.objects.primitives import PRIMITIVES
from vhdrake.objects.sets import TEST_SET_YCB, TRAINING_SET_YCB
from vhdrake.objects.ycb import resolve_ycb_name

OBJECT_SETS = {  # set name -> its objects
    "test": TEST_SET_YCB,
    "training": TRAINING_SET_YCB,
    "primitives": tuple(PRIMITIVES),
}


def resolve_object_names(names) -> list[str]:
    """Load names of ``names`` (library names, mesh files or set names), duplicates dropped,
    order kept. Raises ValueError naming the entry (FileNotFoundError, a missing mesh)."""
    out: list[str] = []
    for raw in names:
        key = str(raw).strip()
        if key in OBJECT_SETS:
            out += OBJECT_SETS[key]
        elif looks_like_mesh_path(key):
            path = Path(key).expanduser()
            if path.suffix.lower() not in MESH_SUFFIXES:
                raise ValueError(f"{raw!r}: expected a mesh file ending in {MESH_SUFFIXES}")
            if not path.is_file():
                raise FileNotFoundError(f"mesh file not found: {raw!r}")
            out.append(str(path.resolve()))
        elif key.lower() in PRIMITIVES:
            out.append(key.lower())
        else:
            out.append(resolve_ycb_name(key))
    return list(dict.fromkeys(out))
