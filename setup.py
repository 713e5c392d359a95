"""Package discovery that pyproject.toml cannot express: the models travel inside the wheel.

The top-level folder ``models/`` (ARMAR-6 SDFormat and its generator, ``package.xml``, the
shipped object models) stays where it is in the repository; the wheel carries it as the data
package ``vhdrake/_models`` (setuptools' ``package-dir`` maps a package to any folder, but
``[tool.setuptools.packages.find]`` cannot add a package that lives outside ``vhdrake/``, so
the package list is computed here). The station's default scenarios ship as package data of
``vhdrake.station.scenarios``. ``vhdrake.core.resources`` finds both in a wheel and in the
checkout. Everything else (metadata, dependencies, tool settings) is in pyproject.toml.
"""

from pathlib import Path

from setuptools import find_namespace_packages, setup

ROOT = Path(__file__).resolve().parent
MODELS_FOLDER = "models"  # relative to ROOT
MODELS_PACKAGE = "vhdrake._models"  # its name inside the installed package


def _data_packages(folder: str, package: str) -> list[str]:
    """``package`` and one package name per sub-folder of ``folder`` (data only, no code)."""
    root = ROOT / folder
    names = [package]
    for sub in sorted(p for p in root.rglob("*") if p.is_dir()):
        parts = sub.relative_to(root).parts
        if "__pycache__" in parts:
            continue
        if not all(part.isidentifier() for part in parts):
            raise ValueError(f"{sub}: folders under {folder}/ need identifier names to ship")
        names.append(".".join([package, *parts]))
    return names


model_packages = _data_packages(MODELS_FOLDER, MODELS_PACKAGE)

setup(
    packages=find_namespace_packages(
        include=["vhdrake", "vhdrake.*"], exclude=["*.__pycache__", "*.__pycache__.*"]
    )
    + model_packages,
    package_dir={MODELS_PACKAGE: MODELS_FOLDER},
    package_data={
        "vhdrake.station.scenarios": ["*.yaml"],
        **{name: ["*"] for name in model_packages},
    },
    exclude_package_data={"": ["*.pyc"]},
)
