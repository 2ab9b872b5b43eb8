"""Core types to wire messages: state names, error codes, display grids."""

import numpy as np
import pytest

from mecanav.se2 import Pose2
from schemas import OccupancyGrid, Pose2D
from services.planner import wire
from services.planner.core import (
    LETHAL,
    Costmap,
    GridGeometry,
    InvalidInput,
    NavProgress,
    NavState,
)


def test_recovering_is_reported_as_following_with_a_message():
    status = NavProgress(
        state=NavState.RECOVERING,
        reason="NoValidTrajectory: no valid trajectory",
        error_code="NoValidTrajectory",
        recoveries=2,
    )
    msg = wire.nav_status(status, Pose2(1.0, 2.0, 0.5), "g1", 7, "map")
    assert msg.state == "following"
    assert msg.error_code == ""  # not failed (yet)
    assert msg.message.startswith("recovering (2) after NoValidTrajectory")
    assert msg.goal.to_2d().yaw == pytest.approx(0.5)


def test_failure_carries_the_planner_error_code():
    status = NavProgress(
        state=NavState.FAILED, reason="GoalOccupied: ...", error_code="GoalOccupied"
    )
    result = wire.nav_result(status, "g1", 1.5, 0.1, 7, "map")
    assert (result.state, result.error_code) == ("failed", "GoalOccupied")
    assert result.final_error_m == 1.5


def test_display_grid_is_downsampled_and_translated():
    cost = np.zeros((8, 8), dtype=np.uint8)
    cost[0, 0] = LETHAL
    cm = Costmap(cost=cost, geometry=GridGeometry(0.05, -1.0, 2.0, 8, 8))
    grid = wire.costmap_grid(cm, 4, 5, "map")
    assert (grid.width, grid.height, grid.resolution_m) == (2, 2, 0.2)
    assert grid.cells_array.tolist() == [[100, 0], [0, 0]]
    assert (grid.origin.x, grid.origin.y) == (-1.0, 2.0)


def test_rotated_maps_are_refused():
    grid = OccupancyGrid(width=1, height=1, origin=Pose2D(yaw=0.3), cells=b"\0")
    with pytest.raises(InvalidInput, match="origin yaw must be 0"):
        wire.grid_geometry(grid)
