"""Frontier exploration on an occupancy grid (numpy + scipy, nothing else).

Errors::

    ExploreError
    └── RobotOutsideMap   the robot's cell is not on the grid
"""

from services.explore.core.frontiers import (
    ExploreError,
    Frontier,
    GridView,
    RobotOutsideMap,
    choose_frontier,
    find_frontiers,
)

__all__ = [
    "ExploreError",
    "Frontier",
    "GridView",
    "RobotOutsideMap",
    "choose_frontier",
    "find_frontiers",
]
