"""The package layout holds: import contracts, pure algorithm layers, LeafSystems in systems/.

import-linter checks the layers and cycles (``[tool.importlinter]`` in pyproject.toml); the
checks here cover what it cannot express: Drake's *systems framework* stays out of the algorithm
layers (its maths, geometry and point-cloud types are fine), every ``LeafSystem`` lives under
``vhdrake/systems/``, modules stay small, and the code cites no document outside the repository.
"""

from __future__ import annotations

import ast
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "vhdrake"

# Layers that hold algorithms and data: no pydrake.systems, no LeafSystem.
ALGORITHM_PACKAGES = (
    "core",
    "robot",
    "objects",
    "surface",
    "perception",
    "control",
    "exploration",
    "grasping",
    "learning",
    "visualization",
)
MAX_MODULE_LINES = 500
# Modules allowed to exceed MAX_MODULE_LINES, with the reason (one concept that needs the room).
LARGE_MODULES: dict[str, str] = {}


def _modules(subpackage: str | None = None) -> list[Path]:
    base = PACKAGE / subpackage if subpackage else PACKAGE
    return sorted(base.rglob("*.py"))


def _imported_modules(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def _leaf_system_classes(path: Path) -> list[str]:
    found = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ClassDef):
            bases = {ast.unparse(b).split(".")[-1] for b in node.bases}
            if "LeafSystem" in bases:
                found.append(node.name)
    return found


@pytest.mark.skipif(
    shutil.which("lint-imports") is None
    and not (Path(sys.executable).parent / "lint-imports").exists(),
    reason="import-linter not installed",
)
def test_import_contracts_are_kept():
    exe = shutil.which("lint-imports") or str(Path(sys.executable).parent / "lint-imports")
    run = subprocess.run([exe, "--no-cache"], cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-2000:]


@pytest.mark.parametrize("subpackage", ALGORITHM_PACKAGES)
def test_algorithm_layers_do_not_use_the_systems_framework(subpackage):
    offenders = {
        str(p.relative_to(ROOT)): sorted(
            m for m in _imported_modules(p) if m.startswith("pydrake.systems")
        )
        for p in _modules(subpackage)
    }
    offenders = {k: v for k, v in offenders.items() if v}
    assert not offenders, f"pydrake.systems imported in an algorithm layer: {offenders}"


def test_leaf_systems_live_under_systems():
    outside = {
        str(p.relative_to(ROOT)): _leaf_system_classes(p)
        for p in _modules()
        if "systems" not in p.relative_to(PACKAGE).parts[:1]
    }
    outside = {k: v for k, v in outside.items() if v}
    assert not outside, f"LeafSystem subclasses outside vhdrake/systems/: {outside}"


def test_modules_stay_small():
    large = {
        str(p.relative_to(ROOT)): n
        for p in _modules()
        if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES
        and str(p.relative_to(PACKAGE)) not in LARGE_MODULES
    }
    assert not large, f"modules over {MAX_MODULE_LINES} lines (split them or justify): {large}"


def test_no_citations_of_documents_outside_the_repository():
    pattern = re.compile(r"DESIGN(\.md)?\s*§|\.\./shared/")
    files = [
        *_modules(),
        *sorted((ROOT / "apps").rglob("*.py")),
        *sorted((ROOT / "tests").rglob("*.py")),
    ]
    hits = [
        f"{p.relative_to(ROOT)}:{i}"
        for p in files
        if p != Path(__file__).resolve()
        for i, line in enumerate(p.read_text().splitlines(), 1)
        if pattern.search(line)
    ]
    assert not hits, f"citations of outside documents: {hits}"
