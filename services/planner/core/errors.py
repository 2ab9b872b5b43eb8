"""The planner core's exceptions (the tree is drawn in the package docstring)."""

from __future__ import annotations


class PlannerError(Exception):
    """Base of every error the planner core raises."""


class InvalidInput(PlannerError, ValueError):
    """An array, pose or parameter had the wrong shape, type or range."""


class PlanningError(PlannerError):
    """The global planner could not produce a path."""


class StartOccupied(PlanningError):
    """The start cell is lethal, inscribed, unknown or outside the costmap."""


class GoalOccupied(PlanningError):
    """The goal cell is lethal, inscribed, unknown or outside the costmap."""


class NoValidPathCouldBeFound(PlanningError):
    """Start and goal are free but no traversable path connects them."""


class PlanningTimeout(PlanningError):
    """The search ran past its time budget."""
