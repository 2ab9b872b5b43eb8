"""Where a process listens when its config names no endpoint: loopback only."""

from __future__ import annotations

import os
import socket
from pathlib import Path

import pytest

from mecanav.runtime import Node, ZenohSettings
from mecanav.runtime.session import listen_endpoints


def _listening() -> list[tuple[str, int]]:
    """This process's listening TCP sockets, (address, port), from /proc."""
    inodes = set()
    for fd in Path("/proc/self/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    found = []
    for table, family in (("tcp", socket.AF_INET), ("tcp6", socket.AF_INET6)):
        for line in Path(f"/proc/self/net/{table}").read_text().splitlines()[1:]:
            fields = line.split()
            local, state, inode = fields[1], fields[3], fields[9]
            if state != "0A" or inode not in inodes:  # 0A: LISTEN
                continue
            hex_address, hex_port = local.split(":")
            raw = bytes.fromhex(hex_address)
            if family == socket.AF_INET:
                raw = raw[::-1]
            else:  # four little-endian 32-bit words
                raw = b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4))
            found.append((socket.inet_ntop(family, raw), int(hex_port, 16)))
    return found


def test_a_peer_with_no_endpoints_listens_on_loopback_only():
    before = set(_listening())
    with Node("peer", ZenohSettings(multicast_scouting=False)):
        opened = set(_listening()) - before
    # Zenoh's own default was tcp/[::]:<port>: every interface, unauthenticated.
    assert opened and all(address == "127.0.0.1" for address, _ in opened), opened


@pytest.mark.parametrize(
    ("settings", "endpoints"),
    [
        (ZenohSettings(), ["tcp/127.0.0.1:0"]),
        (ZenohSettings(mode="router"), ["tcp/127.0.0.1:7447"]),
        (ZenohSettings(mode="client", connect=["tcp/10.0.0.2:7447"]), []),
        (
            ZenohSettings(mode="router", listen=["tcp/0.0.0.0:7447"]),
            ["tcp/0.0.0.0:7447"],
        ),
    ],
)
def test_only_a_config_that_says_so_listens_beyond_this_machine(settings, endpoints):
    assert listen_endpoints(settings) == endpoints
