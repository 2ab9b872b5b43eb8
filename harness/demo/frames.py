"""The world (simulator truth) frame and SLAM's map frame (the start pose)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Planar:
    x: float
    y: float
    yaw: float


@dataclass(frozen=True)
class MapFrame:
    """SLAM's map frame in the world: the robot's start pose."""

    start: Planar

    def to_map(self, p: Planar) -> Planar:
        s = self.start
        c, si = math.cos(s.yaw), math.sin(s.yaw)
        dx, dy = p.x - s.x, p.y - s.y
        return Planar(c * dx + si * dy, -si * dx + c * dy, wrap(p.yaw - s.yaw))

    def to_world(self, p: Planar) -> Planar:
        s = self.start
        c, si = math.cos(s.yaw), math.sin(s.yaw)
        return Planar(
            s.x + c * p.x - si * p.y, s.y + si * p.x + c * p.y, wrap(p.yaw + s.yaw)
        )


def wrap(angle: float) -> float:
    return math.remainder(angle, math.tau)
