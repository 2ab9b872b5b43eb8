"""One mission on the whole stack: past an obstacle the map does not show.

sim (firmware in the loop) + base_driver + lidar + imu_bridge + fusion + amcl +
planner as processes, in real time, on the lab world without its walking
person (``harness.planner.missions``). The goal lies behind the chair leg at
(1.6, 4.3), which is in the world but not in the map: the plan the map alone
gives runs through it, so the robot must see it and go round. Judged against
``sim/truth``: reached within the planner's 5 cm plus a margin for AMCL's
error, no contact at all, facing the goal's heading within 3°.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.planner.missions import Goal, MissionStack, ShortestPath
from mecanav.se2 import Pose2
from services.planner.config import GlobalPlannerConfig
from services.planner.core import Footprint, GlobalCostmap, GlobalPlanner, GridGeometry
from tests.conftest import free_port

pytestmark = [
    pytest.mark.slow,
    pytest.mark.timeout(150),
    pytest.mark.needs_firmware,
]

GOAL = Goal(1.6, 4.85, 90.0, "behind the unmapped chair leg at (1.6, 4.3)")
LEG_XY, LEG_RADIUS_M = (1.6, 4.3), 0.15
# AMCL's error at rest on the lab is a few centimetres (bench missions).
LOCALIZATION_MARGIN_M = 0.05


def _map_plan(loaded, start: Pose2) -> np.ndarray:
    """The plan on the map alone (what the robot knows before it looks)."""
    grid = loaded.grid
    cells = np.asarray(grid.cells)
    geometry = GridGeometry(
        resolution_m=grid.resolution_m,
        origin_x_m=grid.origin.x,
        origin_y_m=grid.origin.y,
        rows=cells.shape[0],
        cols=cells.shape[1],
    )
    footprint = Footprint(length_m=0.4, width_m=0.4)
    costmap = GlobalCostmap(
        cells,
        geometry,
        footprint=footprint,
        occupied_threshold=65,
        obstacle_range_m=2.5,
        raytrace_range_m=3.0,
        inflation_radius_m=0.55,
        cost_scaling_factor=10.0,
    )
    plan = GlobalPlanner(GlobalPlannerConfig()).plan(
        costmap.costmap(), start, GOAL.pose
    )
    return plan.poses


def test_the_robot_goes_round_an_unmapped_obstacle_and_stops_facing_the_goal(
    tmp_path,
):
    with MissionStack("lab", tmp_path, speed=1.0, phone_port=free_port()) as mission:
        s = mission.loaded.start
        start = Pose2(s.x, s.y, s.yaw)
        poses = _map_plan(mission.loaded, start)
        gap = np.hypot(poses[:, 0] - LEG_XY[0], poses[:, 1] - LEG_XY[1]).min()
        # The map's plan passes closer than the robot's half-width plus the leg.
        assert gap < 0.2 + LEG_RADIUS_M, gap
        body = Footprint(length_m=0.4, width_m=0.4)
        shortest = ShortestPath(mission.loaded, body).length_m(start, GOAL.pose)
        out = mission.navigate(GOAL, shortest, limit_s=60.0)
        planner_log = mission.stack.log("planner", lines=15)
    assert out.state == "succeeded", f"{out}\n{planner_log}"
    assert out.collisions == 0, out
    assert out.error_m <= 0.05 + LOCALIZATION_MARGIN_M, out
    assert math.degrees(out.yaw_error_rad) <= 3.0, out
