"""Messages of the robot base: wheel state and the serial link's health."""

from __future__ import annotations

from typing import Literal

import msgspec

from schemas.message import Stamped

LinkState = Literal["disconnected", "handshaking", "connected", "silent"]


class LinkStats(msgspec.Struct, frozen=True, kw_only=True):
    """Counters of the serial link since the driver started."""

    bytes_in: int = 0
    frames_ok: int = 0
    crc_errors: int = 0
    bad_frames: int = 0
    oversized_frames: int = 0
    sequence_gaps: int = 0
    reconnects: int = 0


class WheelState(Stamped, frozen=True, kw_only=True):
    """Per-wheel state (order FL, FR, RL, RR) and the link/watchdog status."""

    targets_mps: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    speeds_mps: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    counts: tuple[int, int, int, int] = (0, 0, 0, 0)
    pwm: tuple[int, int, int, int] = (0, 0, 0, 0)
    link: LinkState = "disconnected"
    watchdog_tripped: bool = False
    imu_ok: bool = True
    firmware_flags: int = 0
    firmware_version: str = ""
    loop_time_us: int = 0
    stats: LinkStats = LinkStats()
