"""Browser commands, the messages they become, and the teleop dead-man."""

from __future__ import annotations

import math

import pytest

from mecanav.robot import Limits
from schemas import Twist, Vector3
from services.console.core import (
    BadCommand,
    Deadman,
    Goal,
    SetPose,
    Stop,
    Teleop,
    navigate_request,
    parse_command,
    pose_estimate,
    teleop_twist,
)


def test_a_pose_estimate_command_is_parsed():
    command = parse_command('{"op": "set_pose", "x": 1.5, "y": -2, "yaw": 0.5}')
    assert command == SetPose(x=1.5, y=-2.0, yaw=0.5)


@pytest.mark.parametrize(
    "text",
    [
        "not json",
        '{"op": "fly"}',
        '{"op": "goal", "x": 1}',
        '{"op": "teleop", "vx": 2.0}',
    ],
)
def test_a_bad_command_says_what_was_expected(text):
    with pytest.raises(BadCommand, match="expected a JSON command with op"):
        parse_command(text)


def test_a_pose_estimate_carries_rviz_covariance():
    """rviz's 2D Pose Estimate: var x = var y = 0.25 m², var yaw = (π/12)²."""
    message = pose_estimate(
        SetPose(x=1.0, y=2.0, yaw=math.pi / 2), 123, 0.5, math.pi / 12
    )
    assert message.frame_id == "map" and message.stamp_ns == 123
    pose = message.pose.pose.to_2d()
    assert (pose.x, pose.y) == (1.0, 2.0)
    assert pose.yaw == pytest.approx(math.pi / 2)
    cov = message.pose.covariance
    assert cov[0] == cov[7] == pytest.approx(0.25)
    assert cov[35] == pytest.approx(0.06853891945200942)
    assert sum(cov) == pytest.approx(0.5 + 0.06853891945200942)


def test_a_goal_becomes_a_navigate_request_in_the_map_frame():
    request = navigate_request(Goal(x=3.0, y=-1.0, yaw=-math.pi / 2), 5)
    assert request.goal.frame_id == "map"
    assert request.goal.pose.to_2d().yaw == pytest.approx(-math.pi / 2)
    assert request.xy_tolerance_m == 0.0


def test_teleop_scales_deflections_and_clamps_to_the_limits():
    limits = Limits(max_vel_x=0.7, max_vel_y=0.3, max_vel_theta=1.0)
    twist = teleop_twist(Teleop(vx=1.0, vy=-1.0, wz=0.5), 0.5, 4.0, limits)
    assert (twist.linear.x, twist.linear.y, twist.angular.z) == (0.5, -0.3, 1.0)


def forward(speed: float = 0.3) -> Twist:
    return Twist(linear=Vector3(x=speed))


def test_the_deadman_holds_the_twist_then_sends_one_zero_on_release():
    deadman = Deadman(timeout_ns=500_000_000)
    assert deadman.step(0) is None
    deadman.hold(forward(), 0, owner=1)
    assert deadman.step(100_000_000) == forward()
    deadman.release(1)
    assert deadman.step(200_000_000) == Twist()
    assert deadman.step(300_000_000) is None


def test_the_deadman_stops_when_the_operator_goes_silent():
    deadman = Deadman(timeout_ns=500_000_000)
    deadman.hold(forward(), 0, owner=1)
    assert deadman.step(500_000_000) == forward()
    assert deadman.step(600_000_000) == Twist()
    assert not deadman.active


def test_another_page_letting_go_does_not_stop_the_driver():
    deadman = Deadman(timeout_ns=500_000_000)
    deadman.hold(forward(), 0, owner=1)
    deadman.release(2)
    assert deadman.step(100_000_000) == forward()


def test_a_stop_command_parses():
    assert parse_command('{"op": "stop"}') == Stop()
