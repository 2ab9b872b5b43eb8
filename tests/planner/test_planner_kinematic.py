"""A planner-only mission: exact base, ideal laser, a box the map does not show."""

import math

import numpy as np

from harness.planner import kinematic
from mecanav.robot import RobotDescription
from mecanav.se2 import Pose2
from services.planner.config import PlannerConfig
from services.planner.core import GridGeometry, NavState


def test_mission_past_an_unmapped_box_ends_at_the_goal_pose_without_contact():
    occ = np.zeros((120, 120), dtype=np.int8)
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = 100  # a 6 m room
    world = occ >= 65
    world[54:66, 54:66] = True  # a 0.6 m box on the straight line, not on the map
    geo = GridGeometry(0.05, 0.0, 0.0, 120, 120)
    result = kinematic.run_mission(
        PlannerConfig(),
        RobotDescription(),
        occ,
        kinematic.GridWorld(world, geo),
        Pose2(1.0, 1.0, 0.0),
        Pose2(5.0, 5.0, math.radians(135)),
    )
    assert result.state is NavState.SUCCEEDED, result.error_code
    assert not result.collided
    assert result.final_error_m <= 0.05
    assert abs(result.final_yaw_error_rad) <= math.radians(3)
