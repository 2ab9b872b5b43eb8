"""``mecanav ls --check SERVICE``: the containers' health check, from liveliness."""

from __future__ import annotations

import subprocess
import sys

import pytest

from mecanav.runtime import Node, ZenohSettings
from tests.conftest import REPO, free_port

pytestmark = pytest.mark.slow


def check(port: int, service: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [
            sys.executable, "-m", "mecanav", "ls", "--check", service,
            "--mode", "client", "--connect", f"tcp/127.0.0.1:{port}",
            "--no-multicast",
        ],
        cwd=REPO, capture_output=True, text=True, timeout=60,
    )  # fmt: skip


def test_check_passes_for_a_live_service_and_fails_for_a_missing_one():
    port = free_port()
    router = ZenohSettings(
        mode="router", listen=[f"tcp/127.0.0.1:{port}"], multicast_scouting=False
    )
    with Node("planner", router):
        alive = check(port, "planner")
        missing = check(port, "slam")
        bad = check(port, "sl/am")
    assert alive.returncode == 0, alive.stderr
    assert alive.stdout == ""
    assert missing.returncode == 1
    assert "slam is not alive" in missing.stderr
    assert bad.returncode == 2


def test_check_fails_when_no_router_answers():
    result = check(free_port(), "planner")
    assert result.returncode != 0
