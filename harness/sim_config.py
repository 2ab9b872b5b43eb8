"""The robot config and world of one simulated run, on private ports and paths.

The one place a sim stack's config is composed: every benchmark, scenario and
test that starts the stack with ``harness.stack.Stack`` writes its config
here. Each run gets its own pseudo-terminal links (under ``run_dir``) and its
own phone UDP port, so parallel runs do not collide. The config is
``config/sim.toml``'s, with those paths and ports replaced and the caller's
overlay merged in section by section.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import msgspec

from services.sim.worlds import read_world_file, world_path

REPO = Path(__file__).resolve().parents[1]
SIM_TOML = REPO / "config" / "sim.toml"
DRIVERS = ("base_driver", "lidar", "imu_bridge")
# How far from the world's start amcl is told the robot may be: its cloud
# spreads this much before the first scan is weighed.
START_STD_M = 0.1
START_STD_YAW_RAD = math.radians(5.0)


def run_config(
    run_dir: Path,
    phone_port: int,
    *,
    world: str = "lab",
    speed: float = 1.0,
    seed: int = 0,
    overlay: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``run_dir/robot.toml``: config/sim.toml on this run's links and
    ports, SLAM's saved files in ``run_dir``, then ``overlay`` (tables merged
    key by key, other values replaced)."""
    data = msgspec.toml.decode(SIM_TOML.read_bytes())
    firmware, lidar = str(run_dir / "base"), str(run_dir / "lidar")
    sim = data["sim"]
    sim.update(world=world, speed=speed, seed=seed)
    sim["wire"].update(firmware_link=firmware, lidar_link=lidar, phone_port=phone_port)
    data["base_driver"]["serial"]["port"] = firmware
    data["lidar"]["port"] = lidar
    data["imu_bridge"]["hyperimu"]["port"] = phone_port
    data.setdefault("slam", {})["files_dir"] = str(run_dir)
    _merge(data, overlay or {})
    path = run_dir / "robot.toml"
    path.write_bytes(msgspec.toml.encode(data))
    return path


def amcl_at(x: float, y: float, yaw: float, **amcl: Any) -> dict[str, Any]:
    """The overlay that starts amcl at a known pose (the world's start, as a
    user would set it), with ``amcl``'s other settings beside it."""
    initial = {
        "x": x,
        "y": y,
        "yaw": yaw,
        "std_x_m": START_STD_M,
        "std_y_m": START_STD_M,
        "std_yaw_rad": START_STD_YAW_RAD,
    }
    return {"amcl": {"use_initial_pose": True, "initial_pose": initial, **amcl}}


def still_world(world: str, out_dir: Path) -> Path:
    """The built-in ``world`` without its moving boxes, as
    ``out_dir/<world>_still.toml``.

    Runs that judge the robot's own collisions or its map against the walls
    use it: a walker crossing the room would bump into a robot standing still
    and leave trails in the map. The fixed obstacles that are not in the map
    (a chair, a bag) stay.
    """
    source = world_path(world)
    spec = read_world_file(source)
    data = msgspec.to_builtins(spec)
    data["map"] = str((source.parent / spec.map).resolve())
    data["moving_boxes"] = []
    path = out_dir / f"{world}_still.toml"
    path.write_bytes(msgspec.toml.encode(data))
    return path


def _merge(base: dict[str, Any], overlay: Mapping[str, Any]) -> None:
    for key, value in overlay.items():
        if isinstance(value, Mapping) and isinstance(base.get(key), dict):
            _merge(base[key], value)
        else:
            base[key] = value
