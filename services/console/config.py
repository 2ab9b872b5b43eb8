"""The console's settings: where it listens, how often it draws, teleop speeds."""

from __future__ import annotations

import math
from typing import Annotated

from msgspec import Meta

from mecanav.settings import Positive, PositiveInt, Section


class TeleopConfig(Section, frozen=True, kw_only=True):
    """Speeds of the on-screen teleop at full deflection, and its dead-man.

    Defaults are ``teleop_twist_keyboard``'s (0.5 m/s, 1.0 rad/s), which the
    seed drove the robot with (thesis §3.3); the robot's limits still clamp.
    """

    linear_mps: Positive = 0.5
    angular_radps: Positive = 1.0
    deadman_s: Positive = 0.5
    """Stop when the browser has said nothing for this long (a lost tab)."""


class ConsoleConfig(Section, frozen=True, kw_only=True):
    """The ``[console]`` section: web server, display rate, downsampling."""

    host: str = "127.0.0.1"
    port: Annotated[int, Meta(ge=0, le=65535)] = 8080
    allowed_hosts: tuple[str, ...] = ()
    """Names the console's address goes by beside ``host``, localhost,
    127.0.0.1 and this machine's name (the laptop's LAN name or address when
    ``host`` is 0.0.0.0); a request naming any other host is refused."""
    display_hz: Positive = 10.0
    """Rate of live frames (scan, particles, poses) and of teleop commands."""
    tile_cells: Annotated[int, Meta(ge=8, le=1024)] = 64
    """Side of the square tiles in which map changes are sent."""
    map_deflate_level: Annotated[int, Meta(ge=0, le=9)] = 1
    scan_max_points: PositiveInt = 720
    particles_max: PositiveInt = 500
    path_max_points: PositiveInt = 400
    alive_period_s: Positive = 2.0
    pose_timeout_s: Positive = 2.0
    """A pose estimate or scan older than this is no longer drawn."""
    tf_tolerance_s: Positive = 0.5
    """How far past the newest transform the display still uses it."""
    converged_std_xy_m: Positive = 0.15
    converged_std_yaw_rad: Positive = math.radians(10.0)
    initial_pose_std_xy_m: Positive = 0.5
    """rviz's 2D Pose Estimate: variance 0.25 m² in x and y."""
    initial_pose_std_yaw_rad: Positive = math.pi / 12.0
    """rviz's 2D Pose Estimate: variance (π/12)² rad² in yaw."""
    call_timeout_s: Positive = 5.0
    save_map_path: str = "map"
    teleop: TeleopConfig = TeleopConfig()
