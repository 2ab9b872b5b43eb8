"""Frontier detection and choice on grids drawn by hand (closed-form answers)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.explore.core import (
    GridView,
    RobotOutsideMap,
    choose_frontier,
    find_frontiers,
)
from services.explore.core.frontiers import frontier_mask, travel_distances

RES = 0.1


def room(rows=40, cols=60) -> np.ndarray:
    """A walled room, all known and free inside."""
    cells = np.zeros((rows, cols), np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = 100
    return cells


def test_the_frontier_is_the_free_column_next_to_unknown_space():
    cells = np.zeros((10, 10), np.int8)
    cells[:, 6:] = -1
    mask = frontier_mask(cells, 25)
    assert mask[:, 5].all()
    assert mask.sum() == 10


def test_travel_distance_on_an_open_grid_is_the_octile_distance():
    grid = GridView(np.zeros((30, 30), np.int8), RES)
    d = travel_distances(grid, (0, 0), 25, clearance_m=0.0)
    assert d[20, 10] == pytest.approx((10 * math.sqrt(2) + 10) * RES)
    assert d[0, 29] == pytest.approx(29 * RES)


def test_a_robot_stopped_beside_a_wall_can_still_leave_it():
    # The robot stands 0.2 m from the west wall, inside the 0.35 m clearance:
    # it reaches the open room through the cells it came by.
    grid = GridView(room(), RES)
    d = travel_distances(grid, (20, 2), 25, clearance_m=0.35)
    assert np.isfinite(d[20, 30])
    assert d[20, 30] == pytest.approx(2.8, abs=0.3)


def test_a_long_frontier_offers_another_goal_away_from_one_already_reached():
    cells = room()
    cells[1:-1, -1] = 0
    cells = np.pad(cells, ((0, 0), (0, 20)), constant_values=-1)
    grid = GridView(cells, RES)
    (first,) = find_frontiers(grid, 3.0, 2.0)
    (second,) = find_frontiers(grid, 3.0, 2.0, avoid=[(first.goal_x, first.goal_y)])
    assert math.hypot(second.goal_x - first.goal_x, second.goal_y - first.goal_y) > 0.5
    assert second.cells == first.cells  # the same cluster, another part of it


def test_free_space_ringed_by_cells_seen_once_still_has_its_frontier():
    # SLAM's live map: free inside, a band of weak evidence (40) at the range
    # edge, unknown beyond; no free cell touches an unknown one.
    cells = room()
    cells[1:-1, -1] = 0
    cells = np.pad(cells, ((0, 0), (0, 20)), constant_values=-1)
    cells[1:-1, 60:63] = 40
    frontiers = find_frontiers(GridView(cells, RES), 3.0, 2.0)
    assert len(frontiers) == 1
    assert frontiers[0].goal_x < 6.0


def test_a_closed_known_room_has_no_frontier():
    assert find_frontiers(GridView(room(), RES), 3.0, 2.0) == []


def test_a_door_to_unknown_space_gives_one_frontier_facing_out():
    cells = room()
    cells[15:25, -1] = 0  # a 1 m door in the east wall
    cells = np.pad(cells, ((0, 0), (0, 20)), constant_values=-1)
    frontiers = find_frontiers(GridView(cells, RES), 3.0, 2.0, clearance_m=0.2)
    assert len(frontiers) == 1
    door = frontiers[0]
    # As close to the door as the 0.2 m clearance from unknown space allows.
    assert door.goal_x == pytest.approx(5.85, abs=0.01)
    assert door.goal_y == pytest.approx(2.0, abs=0.15)
    assert abs(door.goal_yaw) < math.radians(20)  # facing east, into the unknown
    assert door.gain_m2 > 5.0
    assert door.travel_m == pytest.approx(2.8, abs=0.1)


def test_a_frontier_behind_a_wall_is_not_offered():
    cells = room()
    cells[:, 30] = 100  # split the room
    cells[10:30, 45:55] = -1  # unknown patch on the far side
    frontiers = find_frontiers(GridView(cells, RES), 1.0, 2.0)
    assert frontiers == []


def test_the_nearer_of_two_equal_frontiers_wins_and_blacklisting_skips_it():
    cells = room(40, 100)
    cells[15:25, 5:15] = -1  # unknown patch near the robot
    cells[15:25, 85:95] = -1  # the same patch far away
    frontiers = find_frontiers(GridView(cells, RES), 3.0, 2.0, clearance_m=0.2)
    assert len(frontiers) == 2
    near, far = frontiers
    assert near.goal_x < 2.0 < 8.0 < far.goal_x
    assert near.gain_m2 == pytest.approx(far.gain_m2, rel=0.05)
    assert choose_frontier(frontiers, [(near.goal_x, near.goal_y)], 0.5) == far
    assert choose_frontier(frontiers, [], 0.5) == near


def test_a_robot_off_the_map_is_a_clear_error():
    with pytest.raises(RobotOutsideMap, match="outside the 40 x 60 grid"):
        find_frontiers(GridView(room(), RES), -5.0, 2.0)
