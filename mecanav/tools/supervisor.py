"""``mecanav up``: a local Zenoh router and a set of services as child processes.

Each child's output is prefixed with its name; a child that dies is started
again after a back-off (1 s, doubling to 30 s, reset once it has run for a
minute); Ctrl-C stops them all (SIGTERM, then SIGKILL after 5 s).
"""

from __future__ import annotations

import logging
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field

from mecanav.runtime import stop_on_signals

log = logging.getLogger(__name__)

MAX_BACKOFF_S = 30.0
HEALTHY_AFTER_S = 60.0


@dataclass
class Child:
    name: str
    argv: list[str]
    process: subprocess.Popen | None = None
    started_s: float = 0.0
    backoff_s: float = 1.0
    restart_at_s: float = 0.0
    restarts: int = 0
    readers: list[threading.Thread] = field(default_factory=list)


def _pump(child: Child, stream) -> None:
    for line in iter(stream.readline, b""):
        sys.stdout.write(f"[{child.name}] {line.decode(errors='replace')}")
        sys.stdout.flush()


def _start(child: Child) -> None:
    child.process = subprocess.Popen(
        child.argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT
    )
    child.started_s = time.monotonic()
    reader = threading.Thread(
        target=_pump, args=(child, child.process.stdout), daemon=True
    )
    reader.start()
    child.readers = [reader]
    log.info("started %s (pid %d)", child.name, child.process.pid)


def _stop_all(children: list[Child], grace_s: float = 5.0) -> None:
    running = [c for c in children if c.process and c.process.poll() is None]
    for child in reversed(running):
        child.process.terminate()
    deadline = time.monotonic() + grace_s
    for child in running:
        try:
            child.process.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            log.warning(
                "%s did not stop within %.0f s: killing it", child.name, grace_s
            )
            child.process.kill()
            child.process.wait()


def supervise(children: list[Child]) -> int:
    """Run ``children`` until SIGINT/SIGTERM, restarting any that die."""
    stop = threading.Event()
    stop_on_signals(stop.set)
    for child in children:
        _start(child)
    while not stop.wait(0.2):
        now = time.monotonic()
        for child in children:
            if child.process is None:
                if now >= child.restart_at_s:
                    _start(child)
                continue
            code = child.process.poll()
            if code is None:
                if now - child.started_s > HEALTHY_AFTER_S:
                    child.backoff_s = 1.0
                continue
            child.restarts += 1
            log.warning(
                "%s exited with code %d; restarting in %.0f s (restart %d)",
                child.name,
                code,
                child.backoff_s,
                child.restarts,
            )
            child.process = None
            child.restart_at_s = now + child.backoff_s
            child.backoff_s = min(MAX_BACKOFF_S, child.backoff_s * 2)
    _stop_all(children)
    return 0


def plan(services: list[str], endpoint: str, common_args: list[str]) -> list[Child]:
    """The router first, then each service connected to it as a client."""
    python = [sys.executable, "-m", "mecanav"]
    children = [
        Child("router", [*python, "router", "--listen", endpoint, *common_args])
    ]
    for name in services:
        children.append(
            Child(
                name,
                [
                    *python,
                    "run",
                    name,
                    "--mode",
                    "client",
                    "--connect",
                    endpoint,
                    *common_args,
                ],
            )
        )
    return children
