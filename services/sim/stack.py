"""The sim and the Pi-side drivers as processes, on private ports and paths.

Used by the integration test and ``mecanav bench sim``: every run gets its
own pseudo-terminal links (under ``run_dir``), its own phone UDP port and
joins the Zenoh router at ``router``, so parallel runs do not collide.
The config is ``config/sim.toml``'s, with those paths and ports replaced.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import msgspec

REPO = Path(__file__).resolve().parents[2]
SIM_TOML = REPO / "config" / "sim.toml"
DRIVERS = ("base_driver", "lidar", "imu_bridge")


def free_port() -> int:
    """A TCP port on loopback that nobody is listening on right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stack_config(
    run_dir: Path,
    router: str,
    phone_port: int,
    *,
    world: str = "lab",
    speed: float = 1.0,
    seed: int = 0,
) -> Path:
    """Write ``run_dir/robot.toml``: config/sim.toml on this run's links and ports."""
    data = msgspec.toml.decode(SIM_TOML.read_bytes())
    firmware, lidar = str(run_dir / "base"), str(run_dir / "lidar")
    data["zenoh"] = {
        "mode": "client",
        "connect": [router],
        "multicast_scouting": False,
    }
    sim = data["sim"]
    sim.update(world=world, speed=speed, seed=seed)
    sim["wire"].update(firmware_link=firmware, lidar_link=lidar, phone_port=phone_port)
    data["base_driver"]["serial"]["port"] = firmware
    data["lidar"]["port"] = lidar
    data["imu_bridge"]["hyperimu"]["port"] = phone_port
    path = run_dir / "robot.toml"
    path.write_bytes(msgspec.toml.encode(data))
    return path


class Stack:
    """``python -m mecanav run <service> --config <file>`` for each service.

    Children are killed on exit; their stderr goes to ``run_dir/<name>.log``.
    """

    def __init__(
        self, config: Path, services: Sequence[str] = ("sim", *DRIVERS)
    ) -> None:
        self.config = config
        self.services = tuple(services)
        self.children: dict[str, subprocess.Popen] = {}

    def __enter__(self) -> Stack:
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        for name in self.services:
            log = (self.config.parent / f"{name}.log").open("wb")
            self.children[name] = subprocess.Popen(
                [sys.executable, "-m", "mecanav", "run", name, "--config", self.config],
                cwd=REPO,
                env=env,
                stdout=log,
                stderr=subprocess.STDOUT,
            )
            log.close()
        return self

    def dead(self) -> dict[str, int]:
        """Exit codes of the children that have stopped."""
        return {
            name: code
            for name, child in self.children.items()
            if (code := child.poll()) is not None
        }

    def log(self, name: str) -> str:
        return (self.config.parent / f"{name}.log").read_text(errors="replace")

    def __exit__(self, *exc_info) -> None:
        for child in self.children.values():
            if child.poll() is None:
                child.terminate()
        deadline = time.monotonic() + 5.0
        for child in self.children.values():
            try:
                child.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                child.kill()
                child.wait()
