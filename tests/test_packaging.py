"""A non-editable install carries the models and scenarios: build a wheel, use it elsewhere.

The wheel is built from a copy of the files git would ship (tracked or untracked, not ignored),
installed with ``pip install --target`` and imported from a working directory outside the
checkout by the project's interpreter run with ``-S`` (no site initialisation, so the editable
install's import hook is absent) and a ``PYTHONPATH`` of the install target followed by the
venv's site-packages for the dependencies (~7 s). A second test runs a Ray task with a
``runtime_env`` working_dir (~10 s).
"""

import shutil
import subprocess
import sys
import sysconfig
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

CHECK = textwrap.dedent(
    """
    import sys
    from pathlib import Path

    target, checkout = Path(sys.argv[1]), Path(sys.argv[2])

    import vhdrake
    from vhdrake.core import resources

    def installed(path):
        path = Path(path).resolve()
        assert path.is_relative_to(target), f"{path} is not in the install target {target}"
        assert not path.is_relative_to(checkout), f"{path} comes from the checkout"
        return path

    installed(vhdrake.__file__)
    installed(resources.models_dir())
    installed(resources.armar6_sdf())
    installed(resources.armar6_generator())
    installed(resources.primitives_dir() / "box.sdf")

    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    from vhdrake.robot import armar6
    from vhdrake.station import SCENARIO_DIR, load_scenario

    plant = MultibodyPlant(0.0)
    instance = armar6.add_armar6(plant)
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(installed(resources.package_xml())))
    (box,) = parser.AddModels(url="package://vhdrake/objects/primitives/box.sdf")
    plant.Finalize()
    assert plant.num_positions() > 40 and plant.HasBodyNamed("body", box)
    installed(SCENARIO_DIR)
    scenario = load_scenario(installed(resources.scenario_path("grasp_cylinder")))
    assert scenario.object.name == "cylinder"
    from vhdrake.grasping import hand

    installed(hand._GENERATOR)
    print("ok", plant.num_positions())
    """
)


def _shipped_files() -> list[str]:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("needs a git checkout to list the files a wheel is built from")
    out = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=ROOT,
        capture_output=True,
        check=True,
    )
    names = [n for n in out.stdout.decode().split("\0") if n]
    return [n for n in names if (ROOT / n).is_file()]  # drop deleted, not yet committed files


def _copy_shipped_files(destination: Path) -> Path:
    for name in _shipped_files():
        (destination / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, destination / name)
    return destination


def _run(command: list[str]) -> None:
    out = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, f"{command[3:5]} failed:\n{out.stderr[-3000:]}"


def test_wheel_carries_models_and_scenarios(tmp_path):
    source = _copy_shipped_files(tmp_path / "src")
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    _run([*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", str(tmp_path), str(source)])
    (wheel,) = tmp_path.glob("vhdrake-*.whl")
    target = tmp_path / "site"
    _run([*pip, "install", "--no-deps", "--no-index", "--target", str(target), str(wheel)])
    elsewhere = tmp_path / "elsewhere"  # a working directory outside the checkout
    elsewhere.mkdir()
    deps = sysconfig.get_paths()["purelib"]
    out = subprocess.run(
        [sys.executable, "-S", "-c", CHECK, str(target), str(ROOT)],
        cwd=elsewhere,
        env={"PYTHONPATH": f"{target}:{deps}", "HOME": str(tmp_path)},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.startswith("ok")


def test_ray_worker_with_a_working_dir_finds_the_models(tmp_path):
    """A Ray task whose runtime_env working_dir is a copy of the repository (as on a remote
    node) resolves models and scenarios in that copy, not in the driver's checkout. ~10 s."""
    ray = pytest.importorskip("ray")

    def resolve_in_worker():  # nested, so Ray ships it by value (tests/ is not importable there)
        import os

        import vhdrake
        from vhdrake.core import resources

        return os.getcwd(), vhdrake.__file__, resources.armar6_sdf(), resources.scenarios_dir()

    source = _copy_shipped_files(tmp_path / "src")
    ray.init(
        address="local",
        num_cpus=1,
        include_dashboard=False,
        log_to_driver=False,
        runtime_env={"working_dir": str(source)},
    )
    try:
        cwd, package, sdf, scenarios = ray.get(ray.remote(resolve_in_worker).remote())
    finally:
        ray.shutdown()
    copy = Path(cwd).resolve()
    assert not copy.is_relative_to(ROOT)
    for path in (package, sdf, scenarios):
        assert Path(path).resolve().is_relative_to(copy), path
    assert Path(sdf).is_file()
