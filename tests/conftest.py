"""Shared test helpers: free loopback ports, Zenoh settings on 127.0.0.1 only."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from mecanav.runtime import ZenohSettings

REPO = Path(__file__).resolve().parent.parent
SHARED = REPO.parent / "shared"


def wait_until(what: str, ready, timeout_s: float, poll_s: float = 0.01):
    """Poll ``ready`` until it returns something truthy (that value), failing
    the test after ``timeout_s``: a wait on a condition, not a fixed sleep."""
    deadline = time.monotonic() + timeout_s
    while not (value := ready()):
        if time.monotonic() > deadline:
            pytest.fail(f"{what} within {timeout_s} s")
        time.sleep(poll_s)
    return value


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
    can upset: each gets up to two reruns. Fast tests never do."""
    for item in items:
        if item.get_closest_marker("slow") and not item.get_closest_marker("flaky"):
            item.add_marker(pytest.mark.flaky(reruns=2, reruns_delay=2))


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
