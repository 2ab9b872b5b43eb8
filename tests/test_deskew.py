"""De-skewing a revolution measured by a moving robot, in a closed-form square room.

The scan is cast beam by beam from the laser's true pose at each beam's time
(the robot drives and turns at constant rates, as the simulator's lidar does),
the odometry is that same motion at 50 Hz; de-skewed to the reference time,
every endpoint seen from the reference pose must lie on a wall.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanav.deskew import (
    ScanIntake,
    beam_stamps_ns,
    deskew,
    mid_revolution_ns,
    scan_motion,
)
from mecanav.robot import Mount
from mecanav.runtime import TransformBuffer
from schemas import LaserScan, Quaternion, TransformStamped, Vector3

S = 1_000_000_000
HALF_X_M, HALF_Y_M = 2.0, 3.0  # walls at x = ±2, y = ±3
LASER = Mount(x=-0.1, y=0.05, yaw=-math.pi / 2)
BEAMS = 360
REVOLUTION_S = 0.14
START_NS = 10 * S
V_X, V_Y, OMEGA = 0.4, 0.1, 1.0  # body velocity: m/s, m/s, rad/s


def base_pose(t_s: np.ndarray) -> np.ndarray:
    """(N, 3) pose of a base driving at constant body velocity from the origin."""
    t = np.asarray(t_s, dtype=float)
    yaw = OMEGA * t
    # Body velocity rotated by the yaw, integrated in closed form.
    x = (V_X * np.sin(yaw) + V_Y * (np.cos(yaw) - 1)) / OMEGA
    y = (V_X * (1 - np.cos(yaw)) + V_Y * np.sin(yaw)) / OMEGA
    return np.stack([x, y, yaw], axis=-1)


def laser_pose(base: np.ndarray) -> np.ndarray:
    x, y, yaw = base.T
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack(
        [x + c * LASER.x - s * LASER.y, y + s * LASER.x + c * LASER.y, yaw + LASER.yaw],
        axis=-1,
    )


def cast(origin: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Distance from each origin along each heading to the square room's walls."""
    c, s = np.cos(heading), np.sin(heading)
    with np.errstate(divide="ignore"):
        tx = np.where(c > 0, HALF_X_M - origin[:, 0], -HALF_X_M - origin[:, 0]) / c
        ty = np.where(s > 0, HALF_Y_M - origin[:, 1], -HALF_Y_M - origin[:, 1]) / s
    return np.minimum(np.abs(tx), np.abs(ty))


def moving_scan(clockwise: bool = False) -> LaserScan:
    """A head turning counter-clockwise measures beam k at k · increment; one
    turning clockwise (the Delta-2A) measures beam 0 first and then the
    beams from the last down (LaserScan's rule, a negative increment)."""
    increment = (-1 if clockwise else 1) * REVOLUTION_S / BEAMS
    angles = -math.pi + np.arange(BEAMS) * 2 * math.pi / BEAMS
    t_s = np.mod(np.arange(BEAMS) * increment, REVOLUTION_S)
    pose = laser_pose(base_pose(t_s))
    ranges = cast(pose[:, :2], pose[:, 2] + angles).astype(np.float32)
    ranges[::45] = np.inf  # a few beams without a return
    return LaserScan(
        stamp_ns=START_NS,
        angle_min=-math.pi,
        angle_increment=2 * math.pi / BEAMS,
        time_increment=increment,
        scan_time=REVOLUTION_S,
        range_max=12.0,
        ranges=ranges.tobytes(),
    )


def odometry(until_s: float) -> TransformBuffer:
    buffer = TransformBuffer()
    for t_s in np.arange(-0.1, until_s + 1e-9, 0.02):
        x, y, yaw = base_pose(np.array([t_s]))[0]
        buffer.add(
            TransformStamped(
                stamp_ns=START_NS + round(t_s * S),
                frame_id="odom",
                child_frame_id="base_link",
                translation=Vector3(x=x, y=y),
                rotation=Quaternion.from_yaw(yaw),
            )
        )
    return buffer


def wall_distance(ranges: np.ndarray, angles: np.ndarray, ref_s: float) -> np.ndarray:
    """How far each endpoint, seen from the reference pose, lies from a wall."""
    pose = laser_pose(base_pose(np.array([ref_s])))[0]
    hit = np.isfinite(ranges)
    x = pose[0] + ranges[hit] * np.cos(pose[2] + angles[hit])
    y = pose[1] + ranges[hit] * np.sin(pose[2] + angles[hit])
    return np.minimum(np.abs(np.abs(x) - HALF_X_M), np.abs(np.abs(y) - HALF_Y_M))


@pytest.mark.parametrize("clockwise", [False, True])
@pytest.mark.parametrize("ref_fraction", [0.0, 0.5, 1.0])
def test_deskewed_endpoints_lie_on_the_walls_from_the_reference_pose(
    ref_fraction, clockwise
):
    scan = moving_scan(clockwise)
    ref_s = ref_fraction * REVOLUTION_S
    motion = scan_motion(odometry(0.3), scan, "odom", "base_link")
    beams = deskew(scan, motion, LASER, START_NS + round(ref_s * S))
    assert wall_distance(beams.ranges_m, beams.angles_rad, ref_s).max() < 1e-3
    raw_angles = scan.angle_min + scan.angle_increment * np.arange(BEAMS)
    # Without it the seam is smeared by decimetres: the test has teeth.
    assert wall_distance(scan.ranges_m, raw_angles, ref_s).max() > 0.1


def test_odometry_ending_mid_revolution_is_carried_on_at_its_velocity():
    scan = moving_scan()
    motion = scan_motion(odometry(0.07), scan, "odom", "base_link")
    assert motion.stamps_ns[-1] <= START_NS + 0.07 * S
    beams = deskew(scan, motion, LASER, START_NS)
    # The arc's curvature over the extrapolated 70 ms: v·ω·t²/2 ≈ 1 mm at the end.
    assert wall_distance(beams.ranges_m, beams.angles_rad, 0.0).max() < 3e-3


def test_beams_without_a_return_keep_their_angle_and_range():
    scan = moving_scan()
    motion = scan_motion(odometry(0.3), scan, "odom", "base_link")
    beams = deskew(scan, motion, LASER, START_NS)
    raw_angles = scan.angle_min + scan.angle_increment * np.arange(BEAMS)
    assert np.all(np.isinf(beams.ranges_m[::45]))
    np.testing.assert_array_equal(beams.angles_rad[::45], raw_angles[::45])


def test_deskewed_angles_stay_on_the_scans_branch():
    scan = moving_scan()
    motion = scan_motion(odometry(0.3), scan, "odom", "base_link")
    beams = deskew(scan, motion, LASER, START_NS)
    raw_angles = scan.angle_min + scan.angle_increment * np.arange(BEAMS)
    # The robot turns 8° over the turn: no beam moves by more, none wraps by 2π.
    assert np.abs(beams.angles_rad - raw_angles).max() < math.radians(10)


def test_a_still_robot_leaves_the_scan_as_it_was():
    scan = moving_scan()
    buffer = TransformBuffer()
    for t_s in (-0.1, 0.0, 0.1, 0.2):
        buffer.add(
            TransformStamped(
                stamp_ns=START_NS + round(t_s * S),
                frame_id="odom",
                child_frame_id="base_link",
                translation=Vector3(x=1.0, y=-0.5),
                rotation=Quaternion.from_yaw(0.3),
            )
        )
    beams = deskew(scan, scan_motion(buffer, scan, "odom", "base_link"), LASER, 0)
    raw_angles = scan.angle_min + scan.angle_increment * np.arange(BEAMS)
    np.testing.assert_allclose(beams.ranges_m, scan.ranges_m, rtol=1e-6)
    np.testing.assert_allclose(beams.angles_rad, raw_angles, atol=1e-9)


def test_beam_stamps_follow_the_time_increment():
    stamps = beam_stamps_ns(moving_scan())
    span_ns = (BEAMS - 1) / BEAMS * REVOLUTION_S * S
    assert stamps[0] == START_NS
    assert stamps[-1] - stamps[0] == pytest.approx(span_ns, abs=1)


def test_a_clockwise_heads_beam_1_is_its_last():
    stamps = beam_stamps_ns(moving_scan(clockwise=True))
    span_ns = (BEAMS - 1) / BEAMS * REVOLUTION_S * S
    assert stamps[0] == START_NS
    assert stamps[1] - START_NS == pytest.approx(span_ns, abs=1)
    assert np.all(np.diff(stamps[1:]) < 0)


def test_without_odometry_across_the_scan_it_is_taken_as_measured():
    scan = moving_scan()
    intake = ScanIntake(LASER, deskew=True, reference="stamp")
    beams = intake.beams(TransformBuffer(), scan)
    np.testing.assert_array_equal(beams.ranges_m, scan.ranges_m)
    np.testing.assert_array_equal(beams.angles_rad, scan.angles_rad)
    moved = intake.beams(odometry(0.3), scan)
    assert not np.allclose(moved.angles_rad, scan.angles_rad)


def test_the_intake_deskews_to_its_reference_instant_or_not_at_all():
    """SLAM's intake takes the scan from its stamp, AMCL's and the planner's
    from mid-revolution: each is deskew() to that instant; off, as measured."""
    scan, tf = moving_scan(), odometry(0.3)
    motion = scan_motion(tf, scan, "odom", "base_link")
    for reference, at_ns in (("stamp", START_NS), ("middle", mid_revolution_ns(scan))):
        got = ScanIntake(LASER, deskew=True, reference=reference).beams(tf, scan)
        want = deskew(scan, motion, LASER, at_ns)
        np.testing.assert_array_equal(got.angles_rad, want.angles_rad)
        np.testing.assert_array_equal(got.ranges_m, want.ranges_m)
    off = ScanIntake(LASER, deskew=False, reference="middle").beams(tf, scan)
    np.testing.assert_array_equal(off.angles_rad, scan.angles_rad)


def test_mid_revolution_is_half_a_turn_after_the_stamp():
    assert mid_revolution_ns(moving_scan()) == START_NS + 70_000_000
