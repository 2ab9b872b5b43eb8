"""The collision monitor on raw scan points: stop, slow down, let the robot leave."""

import math

import numpy as np

from mecanav.se2 import Pose2, Twist2
from services.planner.config import SafetyConfig
from services.planner.core import CollisionMonitor, Footprint, SafetyAction, Scan

FOOTPRINT = Footprint(length_m=0.4, width_m=0.4)


def monitor_seeing(x: float, y: float) -> CollisionMonitor:
    """A monitor whose laser, at the base's centre, sees one point at (x, y)."""
    monitor = CollisionMonitor(SafetyConfig(), FOOTPRINT)
    scan = Scan(
        ranges_m=np.array([math.hypot(x, y)]),
        angles_rad=np.array([math.atan2(y, x)]),
        range_min_m=0.05,
        range_max_m=8.0,
    )
    monitor.update(scan, Pose2(0.0, 0.0, 0.0))
    return monitor


def test_stops_before_driving_into_a_point_ahead():
    # Front edge at 0.2 m, point at 0.4 m: 0.5 s at 0.5 m/s closes the gap.
    verdict = monitor_seeing(0.4, 0.0).check(Twist2(0.5, 0.0, 0.0))
    assert verdict.action is SafetyAction.STOP
    assert verdict.command == Twist2()


def test_lets_the_robot_back_away_from_a_near_point():
    verdict = monitor_seeing(0.22, 0.0).check(Twist2(-0.3, 0.0, 0.0))
    assert verdict.action is SafetyAction.CLEAR
    assert verdict.command == Twist2(-0.3, 0.0, 0.0)


def test_slows_down_when_approaching_within_the_slowdown_zone():
    # 0.1 m/s toward a point 0.4 m ahead: ends 0.15 m from the edge (< 0.2),
    # well outside the 2 cm stop zone.
    verdict = monitor_seeing(0.4, 0.0).check(Twist2(0.1, 0.0, 0.0))
    assert verdict.action is SafetyAction.SLOWDOWN
    assert verdict.command.vx == 0.1 * SafetyConfig().slowdown_ratio


def test_lateral_motion_is_checked_too():
    verdict = monitor_seeing(0.0, 0.45).check(Twist2(0.0, 0.6, 0.0))
    assert verdict.action is SafetyAction.STOP


def test_turning_a_corner_into_a_point_stops():
    # 5 cm ahead of the front edge, right of centre: turning left swings the
    # front-right corner (radius 0.28 m) through it (radius 0.27 m).
    verdict = monitor_seeing(0.25, -0.1).check(Twist2(0.0, 0.0, 1.0))
    assert verdict.action is SafetyAction.STOP
    turning_right = monitor_seeing(0.25, -0.1).check(Twist2(0.0, 0.0, -1.0))
    assert turning_right.action is not SafetyAction.STOP


def test_far_points_and_empty_scans_leave_commands_alone():
    assert monitor_seeing(3.0, 0.0).check(Twist2(0.7, 0, 0)).action is (
        SafetyAction.CLEAR
    )
    empty = CollisionMonitor(SafetyConfig(), FOOTPRINT)
    assert empty.check(Twist2(0.7, 0, 0)).command == Twist2(0.7, 0, 0)


def test_points_move_with_the_robot_since_the_scan():
    """A point 0.75 m ahead when the scan was taken; the robot has driven
    0.5 m since, so it is 5 cm off the front: a slow creep that is fine as
    the scan saw it is stopped once the point is carried along (and, the
    robot turned to face +y, the point is off its right side)."""
    monitor = CollisionMonitor(SafetyConfig(), FOOTPRINT)
    scan = Scan(
        ranges_m=np.array([0.75]),
        angles_rad=np.array([0.0]),
        range_min_m=0.05,
        range_max_m=8.0,
    )
    monitor.update(scan, Pose2(0.0, 0.0, 0.0), odom_pose=Pose2(1.0, 2.0, 0.0))
    creep = Twist2(0.1, 0.0, 0.0)
    assert monitor.check(creep).action is SafetyAction.CLEAR
    here = Pose2(1.5, 2.0, 0.0)  # 0.5 m on: the point is 0.05 m off the front
    assert monitor.check(creep, here).action is SafetyAction.STOP
    turned = Pose2(1.5, 2.0, math.pi / 2)  # and facing +y: the point is to the right
    strafe_right = Twist2(0.0, -0.1, 0.0)
    assert monitor.check(strafe_right, turned).action is SafetyAction.STOP
    assert monitor.check(Twist2(0.0, 0.1, 0.0), turned).action is SafetyAction.CLEAR
