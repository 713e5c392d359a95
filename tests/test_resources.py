"""vhdrake.core.resources in the checkout: models/ beside the package, scenarios inside it."""

from pathlib import Path

import pytest

from vhdrake.core import resources

ROOT = Path(__file__).resolve().parents[1]


def test_checkout_resolves_models_and_scenarios():
    assert resources.models_dir() == ROOT / "models"
    assert resources.package_xml() == ROOT / "models" / "package.xml"
    assert resources.armar6_sdf() == ROOT / "models" / "armar6" / "armar6.sdf"
    assert resources.armar6_generator().name == "generate_armar6.py"
    assert (resources.primitives_dir() / "box.sdf").is_file()
    assert resources.scenarios_dir() == ROOT / "vhdrake" / "station" / "scenarios"
    assert resources.scenario_path("default") == resources.scenario_path("default.yaml")


def test_unknown_scenario_lists_the_known_ones():
    with pytest.raises(FileNotFoundError, match=r"'no_such'.*grasp_cylinder"):
        resources.scenario_path("no_such")


def test_missing_models_name_both_places(monkeypatch, tmp_path):
    package = tmp_path / "vhdrake"
    package.mkdir()
    (package / "__init__.py").write_text("")
    monkeypatch.setattr(resources, "_package_dir", lambda: package)
    with pytest.raises(FileNotFoundError, match=r"_models.*models"):
        resources.models_dir()
