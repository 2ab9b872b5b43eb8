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
    """The simulator's clock: ``stamp_ns`` is simulated time now."""

    speed: float = 1.0


class Collision(Stamped, frozen=True, kw_only=True):
    """The simulated robot touched something at ``pose`` (true map frame)."""

    pose: Pose2D = Pose2D()
    obstacle: str = ""
