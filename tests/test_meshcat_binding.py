"""Apps' Meshcat listens on this machine only (loopback), not on every network interface."""

from pathlib import Path

import pytest

from vhdrake.visualization import start_meshcat


def _listening_addresses(port: int) -> set[str]:
    """Local IPv4 addresses (hex, as /proc/net/tcp writes them) listening on ``port``."""
    found = set()
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        local, state = line.split()[1], line.split()[3]
        address, port_hex = local.split(":")
        if state == "0A" and int(port_hex, 16) == port:  # 0A = LISTEN
            found.add(address)
    return found


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc/net/tcp")
def test_start_meshcat_binds_loopback_only():
    meshcat = start_meshcat()
    assert meshcat.web_url().startswith("http://localhost:")
    assert _listening_addresses(meshcat.port()) == {"0100007F"}  # 127.0.0.1 only
