"""Where the files that travel with vhdrake live: the ``models/`` tree and the station scenarios.

The repository keeps the robot and object models in the top-level folder ``models/``
(``package.xml`` declares the ROS package ``vhdrake``, so ``package://vhdrake/armar6/armar6.sdf``
is ``models/armar6/armar6.sdf``) and the station's default scenarios in
``vhdrake/station/scenarios/``. A wheel (``pip install .``) carries ``models/`` as the data
package ``vhdrake/_models`` (see setup.py) and the scenarios as package data. Both are found
relative to the imported ``vhdrake`` package (``importlib.resources``), never the working
directory, so the same code works

* in the editable checkout (``models/`` beside ``vhdrake/``),
* from an installed wheel (``site-packages/vhdrake/_models``),
* in Ray workers whose ``runtime_env`` working_dir is a copy of the repository, or that import
  an installed vhdrake.
"""

import hashlib
from importlib import resources
from pathlib import Path

PACKAGE_NAME = "vhdrake"  # ROS package name declared by models/package.xml (package:// URLs)
WHEEL_MODELS_DIR = "_models"  # models/ inside an installed vhdrake package
SCENARIOS_SUBDIR = ("station", "scenarios")  # default scenario YAMLs inside the package


def _package_dir() -> Path:
    """Folder of the imported ``vhdrake`` package (a real directory; zip imports are refused)."""
    root = Path(str(resources.files(PACKAGE_NAME)))
    if not (root / "__init__.py").is_file():
        raise FileNotFoundError(
            f"vhdrake is imported from {str(root)!r}, which is not a folder on disk; install "
            "it as a wheel or editable checkout (zip imports cannot serve model files)"
        )
    return root


def models_dir() -> Path:
    """The models tree (holds ``package.xml``, ``armar6/``, ``objects/``).

    Raises:
        FileNotFoundError: neither ``vhdrake/_models`` (wheel) nor ``models/`` beside the
            package (checkout) holds ``package.xml``; the message lists both places.
    """
    package = _package_dir()
    candidates = (package / WHEEL_MODELS_DIR, package.parent / "models")
    for candidate in candidates:
        if (candidate / "package.xml").is_file():
            return candidate
    raise FileNotFoundError(
        "vhdrake models not found: no package.xml in "
        + " or ".join(repr(str(c)) for c in candidates)
        + " (a wheel built without models/?)"
    )


def package_xml() -> Path:
    """``package.xml`` of the ROS package ``vhdrake`` (for ``PackageMap.AddPackageXml``)."""
    return models_dir() / "package.xml"


def armar6_sdf() -> Path:
    """Our ARMAR-6 model, ``package://vhdrake/armar6/armar6.sdf``."""
    return _existing(models_dir() / "armar6" / "armar6.sdf")


def armar6_digest() -> str:
    """First 12 hex digits of the SHA-256 of ``armar6.sdf``: changes with the robot or hand."""
    return hashlib.sha256(armar6_sdf().read_bytes()).hexdigest()[:12]


def armar6_generator() -> Path:
    """The script that generates ``armar6.sdf`` (the hand geometry is read from it)."""
    return _existing(models_dir() / "armar6" / "generate_armar6.py")


def primitives_dir() -> Path:
    """The shipped primitive object models, ``package://vhdrake/objects/primitives``."""
    return _existing(models_dir() / "objects" / "primitives")


def scenarios_dir() -> Path:
    """The station's default scenario YAMLs (``default.yaml``, ``grasp_cylinder.yaml``, ...)."""
    return _existing(_package_dir().joinpath(*SCENARIOS_SUBDIR))


def scenario_path(name: str) -> Path:
    """A default scenario by name, with or without ``.yaml`` (e.g. ``"grasp_soup_can"``).

    Raises:
        FileNotFoundError: no such scenario; the message lists the available ones.
    """
    folder = scenarios_dir()
    path = folder / (name if name.endswith(".yaml") else f"{name}.yaml")
    if not path.is_file():
        known = sorted(p.stem for p in folder.glob("*.yaml"))
        raise FileNotFoundError(f"scenario {name!r} not found in {str(folder)!r}; known: {known}")
    return path


def _existing(path: Path) -> Path:
    if not path.exists():
        raise FileNotFoundError(f"vhdrake resource missing: {str(path)!r}")
    return path
