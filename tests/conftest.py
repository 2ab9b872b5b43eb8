"""Shared test helpers: free loopback ports, Zenoh settings on 127.0.0.1 only."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

import pytest

from mecanav.runtime import ZenohSettings

REPO = Path(__file__).resolve().parent.parent
SHARED = REPO.parent / "shared"


def pytest_configure(config) -> None:
    config.addinivalue_line(
        "markers",
        "needs_firmware: runs the firmware host library (make -C firmware lib); "
        "skipped, saying so, where it is not built",
    )


def wait_until(
    what: str,
    ready,
    timeout_s: float,
    poll_s: float = 0.01,
    *,
    check=None,
    details=None,
):
    """Poll ``ready`` until it returns something truthy (that value), failing
    the test after ``timeout_s`` with what it waited for: a wait on a
    condition, not a fixed sleep.

    ``check`` runs before each poll and raises when waiting is pointless (a
    child died); ``details()`` is added to the failure (the services' logs).
    """
    deadline = time.monotonic() + timeout_s
    while True:
        if check is not None:
            check()
        if value := ready():
            return value
        if time.monotonic() > deadline:
            extra = f"\n{details()}" if details is not None else ""
            pytest.fail(f"timed out after {timeout_s} s waiting for: {what}{extra}")
        time.sleep(poll_s)  # the poll interval


def wait_matched(
    session,
    keys: str | Iterable[str],
    what: str,
    timeout_s: float = 20.0,
    *,
    queryables: bool = False,
    check=None,
    details=None,
) -> None:
    """Until Zenoh ``session`` knows of a subscriber (with ``queryables``: a
    queryable) on each of ``keys``, so that what it puts (or asks) from now
    on is routed there: the matching status, not a settling time. As
    ``wait_until`` otherwise."""
    declare = session.declare_querier if queryables else session.declare_publisher
    entities = [declare(key) for key in ([keys] if isinstance(keys, str) else keys)]
    try:
        wait_until(
            what,
            lambda: all(e.matching_status.matching for e in entities),
            timeout_s,
            check=check,
            details=details,
        )
    finally:
        for entity in entities:
            entity.undeclare()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def loopback(
    listen_port: int | None = None, connect_port: int | None = None
) -> ZenohSettings:
    """Peer settings on 127.0.0.1 only, multicast scouting off."""
    return ZenohSettings(
        mode="peer",
        listen=[f"tcp/127.0.0.1:{listen_port}"] if listen_port else [],
        connect=[f"tcp/127.0.0.1:{connect_port}"] if connect_port else [],
        multicast_scouting=False,
    )


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Slow tests start real process stacks whose timing a busy 2-core machine
    can upset: each gets up to two reruns. Fast tests never do. Tests marked
    ``needs_firmware`` are skipped, saying why, where the library is not built."""
    from mecanav import firmware_host

    library = firmware_host.library_path()
    no_firmware = pytest.mark.skip(reason=f"{library} not built (make -C firmware lib)")
    for item in items:
        if item.get_closest_marker("slow") and not item.get_closest_marker("flaky"):
            item.add_marker(pytest.mark.flaky(reruns=2, reruns_delay=2))
        if item.get_closest_marker("needs_firmware") and not library.exists():
            item.add_marker(no_firmware)


@pytest.fixture
def port() -> int:
    return free_port()


@pytest.fixture
def spawn() -> Iterator:
    """Start ``python -m ...`` children that are always killed at the end."""
    children: list[subprocess.Popen] = []

    def start(*argv: str, **kwargs) -> subprocess.Popen:
        env = {**os.environ, "PYTHONPATH": str(REPO), **kwargs.pop("env", {})}
        child = subprocess.Popen(
            [sys.executable, *argv],
            cwd=REPO,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            **kwargs,
        )
        children.append(child)
        return child

    yield start
    for child in children:
        if child.poll() is None:
            child.kill()
        child.wait(timeout=10)
        for stream in (child.stdout, child.stderr):
            if stream:
                stream.close()
