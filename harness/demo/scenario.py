"""Per world: the goals the demo drives to and the boxes it puts in the way."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import DemoError


@dataclass(frozen=True)
class Goal:
    """A pose to reach, in the world's (the simulator's truth) frame."""

    name: str
    x: float
    y: float
    yaw: float


@dataclass(frozen=True)
class Spawn:
    """A box added after mapping, before the goal ``before_goal`` is sent."""

    before_goal: int
    x: float
    y: float
    length_m: float
    width_m: float
    yaw: float = 0.0


@dataclass(frozen=True)
class Scenario:
    goals: tuple[Goal, ...]
    spawns: tuple[Spawn, ...]


# The lab: 8 m × 6 m, a table in the middle (x 2.8..5.2, y 2.4..3.6), cupboards
# along the walls; the start is (1, 1). The goals go round the table and back
# home; each box leaves a way past it over a metre wide (the robot is 0.4 m).
LAB = Scenario(
    goals=(
        Goal("east door", 6.2, 1.2, 0.0),
        Goal("north-east corner", 6.8, 5.1, math.pi / 2),
        Goal("south of the table", 4.6, 1.3, math.pi),
        Goal("home", 1.0, 1.0, 0.0),
    ),
    spawns=(
        Spawn(before_goal=0, x=3.6, y=1.1, length_m=0.4, width_m=0.4),
        Spawn(before_goal=1, x=6.6, y=3.0, length_m=0.3, width_m=0.3, yaw=0.4),
    ),
)

SCENARIOS = {"lab": LAB}


def scenario(world: str) -> Scenario:
    """The demo's goals and boxes for a built-in world."""
    try:
        return SCENARIOS[world]
    except KeyError:
        raise DemoError(
            f"no demo goals for world {world!r}: the demo knows "
            f"{', '.join(sorted(SCENARIOS))}"
        ) from None
