"""Nothing is exposed by default: the apps' Meshcat and the benchmarks' local Ray listen on this
machine only (loopback), not on every network interface.

Also home of :class:`ServedApp`, which the browser tests use too: an app run with
``--loop_once --hold S`` keeps serving Meshcat while a test looks at it.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vhdrake.visualization import start_meshcat

ROOT = Path(__file__).resolve().parents[1]
LOOPBACK = {"0100007F", "0000000000000000FFFF00000100007F", "00000000000000000000000001000000"}
# 127.0.0.1 as /proc/net/tcp writes it, ::ffff:127.0.0.1 and ::1 as /proc/net/tcp6 does
needs_proc = pytest.mark.skipif(
    not Path("/proc/net/tcp").exists(), reason="needs Linux /proc/net/tcp"
)

# Each Meshcat app with its quickest settings, and the scene paths its run must draw.
MESHCAT_APPS = {
    "gpis_demo": (
        ["apps/gpis_demo.py", "--object", "box", "--contacts", "12", "--resolution", "24"],
        ["/vhdrake/with_normals/object", "/vhdrake/without_normals/object"],
    ),
    "explore": (
        ["apps/explore.py", "--object", "sphere"],
        ["/vhdrake"],
    ),
    "explore_station": (
        ["apps/explore_station.py", "--touches", "0"],
        ["/vhdrake/station", "/vhdrake/s2/visual", "/vhdrake/s2/estimate"],
    ),
    "plan_grasps": (
        ["apps/plan_grasps.py", "--standin", "--object", "013_apple", "--num_candidates", "16"],
        ["/vhdrake/grasps/ground_truth", "/vhdrake/grasps/gpis", "/vhdrake/grasps/hand"],
    ),
    "view_station": (
        ["apps/view_station.py"],
        ["/vhdrake/station"],
    ),
}


def listening_addresses(port: int) -> set[str]:
    """Local addresses (hex, as /proc/net/tcp{,6} write them) listening on TCP ``port``."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not Path(table).exists():
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, port_hex = local.split(":")
            if state == "0A" and int(port_hex, 16) == port:  # 0A = LISTEN
                found.add(address)
    return found


class ServedApp:
    """``python APP ARGS --loop_once --hold S`` in the background; :meth:`wait_until_serving`
    returns its Meshcat URL once the run is over and Meshcat is being held open."""

    def __init__(self, args: list[str], hold: float = 60.0, extra: tuple[str, ...] = ()):
        self.proc = subprocess.Popen(
            [sys.executable, *args, "--loop_once", "--hold", str(hold), *extra],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        self.output: list[str] = []
        self.url: str | None = None

    def wait_until_serving(self, timeout: float = 50.0) -> str:
        """The app's Meshcat URL, after it printed "Serving Meshcat"."""
        os.set_blocking(self.proc.stdout.fileno(), False)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            line = self.proc.stdout.readline()
            if not line:
                if self.proc.poll() is not None:
                    break
                time.sleep(0.1)
                continue
            self.output.append(line)
            found = re.search(r"Meshcat: open (http://\S+)", line)
            if found:
                self.url = found.group(1)
            if line.startswith("Serving Meshcat"):
                assert self.url is not None, "".join(self.output)
                return self.url
        raise AssertionError("app never served Meshcat:\n" + "".join(self.output)[-3000:])

    def port(self) -> int:
        return int(self.url.rsplit(":", 1)[1].strip("/"))

    def stop(self) -> None:
        """Ctrl-C, as a user would; kill if it does not quit within 10 s."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


@needs_proc
def test_start_meshcat_binds_loopback_only():
    meshcat = start_meshcat()
    assert meshcat.web_url().startswith("http://localhost:")
    assert listening_addresses(meshcat.port()) == {"0100007F"}  # 127.0.0.1 only


@needs_proc
@pytest.mark.parametrize("app", sorted(MESHCAT_APPS))
def test_default_app_meshcat_listens_on_loopback_only(app):
    args, _ = MESHCAT_APPS[app]
    with ServedApp(args, hold=30.0) as served:
        served.wait_until_serving()
        addresses = listening_addresses(served.port())
        assert served.url.startswith("http://localhost:")
        assert addresses and addresses <= LOOPBACK, addresses


@needs_proc
def test_meshcat_host_exposes_it_when_asked():
    """``--meshcat_host '*'`` is the explicit way to listen on every interface."""
    args, _ = MESHCAT_APPS["view_station"]
    with ServedApp(args, hold=30.0, extra=("--meshcat_host", "*")) as served:
        served.wait_until_serving()
        assert listening_addresses(served.port()) - LOOPBACK  # 0.0.0.0 / [::]


def _descendants(pid: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(entry.name))
    found, todo = set(), [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found.add(child)
            todo.append(child)
    return found


def _listening_sockets_of(pids: set[int]) -> dict[str, str]:
    """Socket inode → local address of the TCP sockets that ``pids`` listen on."""
    inodes = set()
    for pid in pids:
        try:
            for fd in Path(f"/proc/{pid}/fd").iterdir():
                target = os.readlink(fd)
                if target.startswith("socket:["):
                    inodes.add(target[8:-1])
        except OSError:
            continue
    found = {}
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] == "0A" and fields[9] in inodes:
                found[fields[9]] = fields[1].split(":")[0]
    return found


@needs_proc
def test_local_ray_listens_on_loopback_only_without_dashboard():
    ray = pytest.importorskip("ray")
    from vhdrake.experiments.runner import loopback_only_ray, ray_init_kwargs

    if ray.is_initialized():
        pytest.skip("a Ray instance is already running in this process")
    init = ray_init_kwargs(1, None)
    assert init["include_dashboard"] is False
    saved = os.environ.get("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER")
    # Sockets this process already listens on (e.g. a Meshcat of another test) are not Ray's.
    before = _listening_sockets_of({os.getpid()})
    with loopback_only_ray():
        ray.init(**init)
    try:
        assert ray.get(ray.remote(lambda: 1).remote()) == 1
        sockets = _listening_sockets_of(_descendants(os.getpid()) | {os.getpid()})
        addresses = {a for inode, a in sockets.items() if inode not in before}
    finally:
        ray.shutdown()
    assert addresses and addresses <= LOOPBACK, addresses  # GCS, raylet, workers, agents
    assert os.environ.get("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER") == saved  # restored


def test_an_address_joins_a_cluster_instead():
    from vhdrake.experiments.runner import ray_init_kwargs

    init = ray_init_kwargs(2, "auto")
    assert init["address"] == "auto" and "num_cpus" not in init
    assert "_node_ip_address" not in init and init["include_dashboard"] is False
