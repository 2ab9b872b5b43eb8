"""The demo's processes: the stack, plus SLAM and AMCL started and stopped apart."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from harness.sim_config import DRIVERS, run_config
from harness.stack import Part, Stack, StackError, tail

from .cpu import HARNESS, CpuMeter
from .errors import DemoError

# Up for the whole demo; slam and amcl take turns as the localizer.
STEADY = ("sim", *DRIVERS, "fusion", "planner", "console")


def demo_config(
    run_dir: Path,
    phone_port: int,
    console_port: int,
    *,
    world: str,
    speed: float,
    seed: int,
    explore_clearance_m: float,
    map_dir: Path,
) -> Path:
    """The simulated robot's config, with the console on ``console_port``
    and SLAM's saved files in ``map_dir``.

    Frontier goals keep ``explore_clearance_m`` from walls: more than the
    planner's inscribed radius plus a cell, so a goal picked on SLAM's map is
    not inside the planner's inflated costmap (which also marks what the
    scans see).
    """
    overlay = {
        "console": {"port": console_port},
        "explore": {"clearance_m": explore_clearance_m},
        "slam": {"files_dir": str(map_dir)},
    }
    return run_config(
        run_dir, phone_port, world=world, speed=speed, seed=seed, overlay=overlay
    )


class DemoStack:
    """``Stack`` of the steady services, and the localizers as extra children."""

    def __init__(self, run_dir: Path, config: Path, start_timeout_s: float) -> None:
        self.run_dir = run_dir
        self.config = config
        self.start_timeout_s = start_timeout_s
        self.stack = Stack(
            [Part(s) for s in STEADY],
            log_dir=run_dir / "logs",
            config=config,
            sim_time=True,
            own_router=True,
            start_timeout_s=start_timeout_s,
        )
        self._extra: dict[str, subprocess.Popen] = {}
        self._logs: dict[str, object] = {}
        self.meter = CpuMeter(self.pids)

    def __enter__(self) -> DemoStack:
        self.meter.__enter__()
        self.stack.__enter__()
        return self

    def __exit__(self, *exc_info) -> None:
        try:
            for name in list(self._extra):
                self.stop(name)
            self.meter.sample()
        finally:
            self.meter.__exit__(*exc_info)
            self.stack.__exit__(*exc_info)

    def pids(self) -> dict[str, int]:
        """Every live child by service name, and this process as ``demo``."""
        children = {**self.stack.children(), **self._extra}
        out = {name: c.pid for name, c in children.items() if c.poll() is None}
        out[HARNESS] = os.getpid()
        return out

    @property
    def node(self):
        assert self.stack.node is not None
        return self.stack.node

    def _spawn(self, name: str, command: list[str], log_name: str) -> None:
        """``mecanav <command>`` on the stack's router, in sim time."""
        log_file = open(self.run_dir / "logs" / f"{log_name}.log", "w")  # noqa: SIM115
        self._logs[name] = log_file
        self._extra[name] = subprocess.Popen(
            [
                sys.executable, "-m", "mecanav", *command,
                "--mode", "client", "--connect", self.stack.endpoint,
                "--robot", self.stack.robot, "--no-multicast",
                "--config", str(self.config), "--sim-time",
            ],
            stdout=log_file,
            stderr=subprocess.STDOUT,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
            start_new_session=True,
        )  # fmt: skip

    def run_to_end(self, name: str, command: list[str], log_name: str) -> int:
        """Run ``mecanav <command>`` (``mecanav explore``) until it exits, checking
        the other services meanwhile; its exit code."""
        self._spawn(name, command, log_name)
        child = self._extra[name]
        try:
            while child.poll() is None:
                self.check()
                time.sleep(0.2)
        finally:
            self.stop(name)
        return child.returncode

    def start(self, service: str) -> None:
        """Start ``service`` on the stack's router and wait for its token."""
        self._spawn(service, ["run", service], service)
        deadline = time.monotonic() + self.start_timeout_s
        wanted = self.node.keys.alive(service)
        while wanted not in self.node.alive():
            self.check()
            if time.monotonic() > deadline:
                raise DemoError(
                    f"{service} not alive after {self.start_timeout_s:.0f} s\n"
                    f"{self.log(service)}"
                )
            time.sleep(0.2)

    def stop(self, service: str, grace_s: float = 10.0) -> None:
        """SIGTERM ``service`` (started with :meth:`start`), then SIGKILL."""
        self.meter.sample()  # its last seconds count
        child = self._extra.pop(service)
        if child.poll() is None:
            child.terminate()
        try:
            child.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
        self._logs.pop(service).close()

    def check(self) -> None:
        """Raise ``DemoError`` if any service has died."""
        try:
            self.stack.check()
        except StackError as err:
            raise DemoError(str(err)) from err
        for name, child in self._extra.items():
            if child.poll() is not None:
                raise DemoError(
                    f"{name} exited with code {child.returncode}\n{self.log(name)}"
                )

    def log(self, service: str) -> str:
        return f"--- {service}.log ---\n" + tail(
            self.run_dir / "logs" / f"{service}.log"
        )
