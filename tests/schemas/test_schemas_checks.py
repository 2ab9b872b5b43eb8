"""schemas.checks: the values a command or request must have to be acted on."""

from __future__ import annotations

import math

import pytest

from schemas import (
    LaserScan,
    NavigateToPoseRequest,
    OccupancyGrid,
    Odometry,
    Pose,
    Pose2D,
    PoseStamped,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
    Quaternion,
    SaveMapRequest,
    SetPoseRequest,
    TransformStamped,
    Twist,
    TwistStamped,
    TwistWithCovariance,
    Vector3,
)
from schemas.checks import problem


def set_pose(pose: Pose, covariance=()) -> SetPoseRequest:
    return SetPoseRequest(
        pose=PoseWithCovarianceStamped(
            pose=PoseWithCovariance(pose=pose, covariance=covariance)
        )
    )


@pytest.mark.parametrize(
    "message",
    [
        TwistStamped(twist=Twist(linear=Vector3(x=0.7), angular=Vector3(z=-1.0))),
        set_pose(Pose.planar(-3.0, 1e5, math.pi), (0.25,) + (0.0,) * 35),
        NavigateToPoseRequest(goal=PoseStamped(pose=Pose.planar(1, 2, 3))),
        SaveMapRequest(path="maps/lab"),
        # Any non-zero quaternion is a rotation once normalised.
        PoseStamped(pose=Pose(orientation=Quaternion(z=3.0, w=4.0))),
    ],
)
def test_what_a_robot_can_act_on_passes(message):
    assert problem(message) is None


@pytest.mark.parametrize(
    ("message", "says"),
    [
        (
            TwistStamped(twist=Twist(linear=Vector3(x=math.inf))),
            "twist.linear.x: expected a finite number, got inf",
        ),
        (
            TwistStamped(twist=Twist(angular=Vector3(z=math.nan))),
            "twist.angular.z: expected a finite number, got nan",
        ),
        (
            TwistStamped(twist=Twist(linear=Vector3(y=-1e12))),
            "twist.linear.y: expected within ±100 m/s, got -1000000000000.0",
        ),
        (
            set_pose(Pose.planar(math.nan, 0.0, 0.0)),
            "pose.pose.pose.position.x: expected a finite number",
        ),
        (
            set_pose(Pose.planar(1e7, 0.0, 0.0)),
            "pose.pose.pose.position.x: expected within ±1e+06 m, got 10000000.0",
        ),
        (
            set_pose(Pose.planar(0.0, 0.0, 0.0), (math.nan,) * 36),
            "pose.pose.covariance[0]: expected a finite number",
        ),
        (
            set_pose(Pose.planar(0.0, 0.0, 0.0), (0.25,) * 5),
            "pose.pose.covariance: expected 0 or 36 entries (6 x 6), got 5",
        ),
        (
            PoseStamped(pose=Pose(orientation=Quaternion(w=0.0))),
            "pose.orientation: expected a rotation",
        ),
        (
            PoseStamped(pose=Pose(orientation=Quaternion(x=1e200, w=1e200))),
            "pose.orientation: expected a rotation",
        ),
        (
            NavigateToPoseRequest(xy_tolerance_m=math.inf),
            "xy_tolerance_m: expected a finite number",
        ),
        (
            SaveMapRequest(path="x" * 5000),
            "path: expected at most 4096 characters, got 5000",
        ),
        (
            PoseStamped(frame_id="m" * 5000),
            "frame_id: expected at most 4096 characters",
        ),
        # What services compute from: a scan's timing killed amcl and the
        # planner (NaN, then 1e308 s: mid_revolution_ns overflowed); a map
        # 1e12 m away overflowed the planner's costmap window.
        (LaserScan(scan_time=math.nan), "scan_time: expected a finite number"),
        (LaserScan(scan_time=1e308), "scan_time: expected 0 to 60, got 1e+308"),
        (LaserScan(range_max=-1.0), "range_max: expected 0 to 10000"),
        (
            OccupancyGrid(origin=Pose2D(x=1e12)),
            "origin.x: expected within ±1e+06 m",
        ),
        (OccupancyGrid(resolution_m=0.0), "resolution_m: expected 0.001 to 100"),
        (
            TransformStamped(translation=Vector3(x=math.inf)),
            "translation.x: expected a finite number",
        ),
        (
            Odometry(twist=TwistWithCovariance(twist=Twist(linear=Vector3(x=1e9)))),
            "twist.twist.linear.x: expected within ±100 m/s",
        ),
    ],
)
def test_what_no_robot_can_act_on_is_refused_naming_the_field(message, says):
    found = problem(message)
    assert found is not None and found.startswith(says), found


def test_a_quaternion_that_is_not_unit_length_still_gives_its_yaw():
    # (0, 0, 3, 4) is 5 × the rotation by 2·atan2(3, 4) about +z.
    assert Quaternion(z=3.0, w=4.0).yaw == pytest.approx(2 * math.atan2(3.0, 4.0))
    assert Quaternion.from_yaw(-2.5).yaw == pytest.approx(-2.5)
