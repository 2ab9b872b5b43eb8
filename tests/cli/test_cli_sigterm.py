"""A ``mecanav bench`` stopped with SIGTERM takes its stack of processes with it."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import REPO, wait_until


def children(pid: int) -> set[int]:
    """Every live process below ``pid``."""
    found: set[int] = set()
    todo = [pid]
    while todo:
        for task in Path(f"/proc/{todo.pop()}/task").glob("*"):
            try:
                kids = {int(k) for k in (task / "children").read_text().split()}
            except OSError:
                continue
            todo += kids - found
            found |= kids
    return found


def is_service(pid: int) -> bool:
    """``mecanav run <service>``."""
    try:
        return b"run" in Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return False


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(") ")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.slow
@pytest.mark.timeout(120)
@pytest.mark.needs_firmware
def test_sigterm_to_a_bench_stops_every_service_it_started():
    bench = subprocess.Popen(
        [sys.executable, "-m", "mecanav", "bench", "soak", "--sim-hours", "1"],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:

        def running() -> None:
            assert bench.poll() is None, bench.stderr.read()

        def services() -> set[int]:
            found = {p for p in children(bench.pid) if is_service(p)}
            return found if len(found) >= 7 else set()

        # sim, the drivers, fusion, amcl, planner
        started = wait_until("the soak's stack", services, 60.0, 0.2, check=running)
        bench.send_signal(signal.SIGTERM)
        assert bench.wait(timeout=40) == 128 + signal.SIGTERM
        wait_until(
            "the services to exit",
            lambda: not [p for p in started if alive(p)],
            10.0,
            0.1,
        )
    finally:
        if bench.poll() is None:
            bench.kill()
            bench.wait()
