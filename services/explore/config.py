"""The ``[explore]`` section: how frontiers are found, scored and visited."""

from __future__ import annotations

from typing import Annotated

from msgspec import Meta

from mecanav.settings import NonNegative, Positive, Section


class ExploreConfig(Section, frozen=True, kw_only=True):
    """Frontier exploration (Yamauchi 1997) with gain-versus-cost selection."""

    free_threshold: Annotated[int, Meta(ge=0, le=100)] = 25
    """Cells below this occupancy (0..100) count as free."""
    min_frontier_cells: Annotated[int, Meta(ge=1)] = 8
    """Smaller frontier clusters are noise (a gap between two scans)."""
    clearance_m: Positive = 0.25
    """Goals and paths keep this far from obstacles (≥ the footprint's radius)."""
    approach_m: Positive = 1.0
    """A frontier's goal may stand this far from it (frontiers hug unknown space)."""
    sensor_range_m: Positive = 3.0
    """Unknown cells this close to a frontier count as its information gain."""
    gain_weight: NonNegative = 1.0
    """Score = gain_weight · gain (m² of unknown) − cost_weight · travel (m)."""
    cost_weight: NonNegative = 1.0
    blacklist_radius_m: Positive = 0.5
    """A goal that failed blocks frontiers this close to it."""
    budget_s: Positive = 900.0
    """Exploration stops after this long even if frontiers remain."""
    goal_timeout_s: Positive = 120.0
    replan_period_s: Positive = 2.0
