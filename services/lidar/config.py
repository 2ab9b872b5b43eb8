"""Configuration of the lidar service (the ``[lidar]`` section of the robot's TOML)."""

from __future__ import annotations

import math
from typing import Annotated, Literal

from msgspec import Meta

from mecanav.settings import PositiveInt, Section, require_below

Angle = Annotated[float, Meta(ge=-2 * math.pi, le=2 * math.pi)]


class CropSector(Section, frozen=True, kw_only=True):
    """A laser-frame sector to mask, counter-clockwise from start to end (rad)."""

    start_rad: Angle
    end_rad: Angle


class LidarConfig(Section, frozen=True, kw_only=True):
    """Which lidar, where it is plugged in, and how its revolutions become scans.

    Defaults are the seed's Delta-2A (thesis table 2.2: 230400 baud, 8N1,
    0.13-8 m, 5000 samples/s); ``docs/devices.md`` adds the 115200 fallback.
    ``range_min_m`` / ``range_max_m`` override the model's datasheet limits
    (``"model"``: keep them). ``clockwise``: the device's angles grow
    clockwise seen from above, as 3irobotics' own ROS node assumes (it files
    angle a under beam 359 − a); the laser-frame angle is then 2π − a.
    """

    model: Literal["delta2a", "rplidar", "ld06"] = "delta2a"
    port: str = "/dev/ttyUSB0"
    baud_candidates: Annotated[tuple[PositiveInt, ...], Meta(min_length=1)] = (
        230400,
        115200,
    )
    detect_budget_bytes: Annotated[int, Meta(gt=0)] = 2048
    detect_timeout_s: Annotated[float, Meta(gt=0)] = 1.0
    silence_timeout_s: Annotated[float, Meta(gt=0)] = 2.0
    # A head reporting less than this is not spinning (the Delta-2A turns at
    # 4-10 rev/s, table 2.2): its frames make no scan and the status is an error.
    min_speed_rev_s: Annotated[float, Meta(ge=0)] = 1.0
    status_period_s: Annotated[float, Meta(gt=0)] = 1.0
    read_timeout_s: Annotated[float, Meta(gt=0)] = 0.02
    read_bytes: Annotated[int, Meta(gt=0)] = 4096
    reconnect_period_s: Annotated[float, Meta(gt=0)] = 1.0
    frame_id: str = "laser"
    # Beams per scan: "native" keeps one per sample the head measured (see
    # AssemblerParams.bins), a number re-bins every revolution to that many.
    bins: Annotated[int, Meta(ge=1, le=8192)] | Literal["native"] = "native"
    crop: tuple[CropSector, ...] = ()
    min_range_m: Annotated[float, Meta(ge=0)] = 0.0
    range_min_m: Annotated[float, Meta(ge=0)] | Literal["model"] = "model"
    range_max_m: Annotated[float, Meta(gt=0)] | Literal["model"] = "model"
    clockwise: bool = True
    max_gap_rad: Annotated[float, Meta(gt=0, le=2 * math.pi)] = math.radians(10.0)
    publish_incomplete: bool = False
    rplidar_motor_pwm: Annotated[int, Meta(ge=0, le=1023)] = 660

    def __post_init__(self) -> None:
        require_below(self, "range_min_m", "range_max_m")
        require_below(self, "min_range_m", "range_max_m")
