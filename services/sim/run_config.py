"""The robot config of one simulated run, on private ports and paths.

Used by the integration test and ``mecanav bench sim`` with
``mecanav.stack.Stack``: every run gets its own pseudo-terminal links (under
``run_dir``) and its own phone UDP port, so parallel runs do not collide. The
config is ``config/sim.toml``'s, with those paths and ports replaced.
"""

from __future__ import annotations

from pathlib import Path

import msgspec

REPO = Path(__file__).resolve().parents[2]
SIM_TOML = REPO / "config" / "sim.toml"
DRIVERS = ("base_driver", "lidar", "imu_bridge")


def run_config(
    run_dir: Path,
    phone_port: int,
    *,
    world: str = "lab",
    speed: float = 1.0,
    seed: int = 0,
) -> Path:
    """Write ``run_dir/robot.toml``: config/sim.toml on this run's links and
    ports, SLAM's saved files in ``run_dir``."""
    data = msgspec.toml.decode(SIM_TOML.read_bytes())
    firmware, lidar = str(run_dir / "base"), str(run_dir / "lidar")
    sim = data["sim"]
    sim.update(world=world, speed=speed, seed=seed)
    sim["wire"].update(firmware_link=firmware, lidar_link=lidar, phone_port=phone_port)
    data["base_driver"]["serial"]["port"] = firmware
    data["lidar"]["port"] = lidar
    data["imu_bridge"]["hyperimu"]["port"] = phone_port
    data.setdefault("slam", {})["files_dir"] = str(run_dir)
    path = run_dir / "robot.toml"
    path.write_bytes(msgspec.toml.encode(data))
    return path
