"""The world (simulator truth) frame and SLAM's map frame (the start pose)."""

from __future__ import annotations

from dataclasses import dataclass

from mecanav.se2 import Pose2


@dataclass(frozen=True)
class MapFrame:
    """SLAM's map frame in the world: the robot's start pose."""

    start: Pose2

    def to_map(self, p: Pose2) -> Pose2:
        return self.start.between(p)

    def to_world(self, p: Pose2) -> Pose2:
        return self.start.compose(p)
