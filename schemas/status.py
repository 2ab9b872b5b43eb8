"""Health messages: diagnostics of a service or device, simulator events."""

from __future__ import annotations

from typing import Literal

from schemas.geometry import Pose2D
from schemas.message import Stamped

Level = Literal["ok", "warn", "error", "stale"]


class Diagnostics(Stamped, frozen=True, kw_only=True):
    """A service's or device's health: a level, a sentence, and named figures."""

    service: str = ""
    level: Level = "ok"
    message: str = ""
    values: dict[str, float] = {}


class Clock(Stamped, frozen=True, kw_only=True):
    """The simulator's clock: ``stamp_ns`` is simulated time now.

    ``run_id`` changes when a simulator (re)starts, so followers know that
    time went back to zero instead of waiting for it to catch up.
    """

    speed: float = 1.0
    run_id: str = ""


class Collision(Stamped, frozen=True, kw_only=True):
    """The simulated robot touched something at ``pose`` (true map frame)."""

    pose: Pose2D = Pose2D()
    obstacle: str = ""
    robot_speed_m_s: float = 0.0
    """How fast any point of the footprint was driven at the contact (added
    after ``obstacle``): about zero when something walked into a robot at rest."""


class SpawnObstacle(Stamped, frozen=True, kw_only=True):
    """Put an obstacle into the simulated world (true map frame) from now on.

    ``shape`` is ``"box"`` (``length_m`` along ``yaw``, ``width_m`` across) or
    ``"circle"`` (``radius_m``); ``x``, ``y`` is its centre in metres.
    """

    shape: str = "box"
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    length_m: float = 0.0
    width_m: float = 0.0
    radius_m: float = 0.0
