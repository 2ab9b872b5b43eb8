"""Replaying ROS 1 and ROS 2 bags written here with rosbags' own writers:
synthetic 360° scans of a known room, with and without odometry."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from slam_synthetic import cast, room

from mecanav.cli import main
from mecanav.se2 import between, compose
from services.slam.bags import BagError, bag_scans, is_bag, replay_bag
from services.slam.config import SlamConfig
from services.slam.datasets import Odometry, find_datasets, read_carmen, read_tum

rosbags = pytest.importorskip("rosbags")
from rosbags.rosbag1 import Writer as Writer1  # noqa: E402
from rosbags.rosbag2 import Writer as Writer2  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

DATASETS = find_datasets()
INTEL = DATASETS / "intel"
ANGLES = np.linspace(-math.pi, math.pi, 360, endpoint=False)
START_NS = 1_700_000_000_000_000_000
PERIOD_NS = 140_000_000  # about 7 Hz, as the Delta-2A
CFG = SlamConfig(laser_min_dist=0.13, laser_max_dist=8.0, map_size=256)
SCANS = 40


def truth(k: int) -> np.ndarray:
    """The robot's pose at scan k: 5 cm and 2° further each scan."""
    return np.array([-2.013 + 0.05 * k, -0.987 + 0.02 * k, math.radians(2.0 * k)])


def _time(ts, ns: int):
    return ts.types["builtin_interfaces/msg/Time"](
        sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000
    )


def _header(ts, ns: int, frame: str, ros1: bool):
    header = ts.types["std_msgs/msg/Header"]
    extra = {"seq": 0} if ros1 else {}
    return header(stamp=_time(ts, ns), frame_id=frame, **extra)


def _scan(ts, k: int, ros1: bool, mount=(0.0, 0.0, 0.0)):
    ranges = cast(room(), compose(truth(k), np.array(mount)), ANGLES, 8.0)
    # ROS marks a missing return with a value outside [range_min, range_max].
    ranges = np.where(np.isfinite(ranges), ranges, 0.0).astype(np.float32)
    return ts.types["sensor_msgs/msg/LaserScan"](
        header=_header(ts, START_NS + k * PERIOD_NS, "laser", ros1),
        angle_min=float(ANGLES[0]),
        angle_max=float(ANGLES[-1]),
        angle_increment=float(ANGLES[1] - ANGLES[0]),
        time_increment=0.0,
        scan_time=PERIOD_NS / 1e9,
        range_min=0.13,
        range_max=8.0,
        ranges=ranges,
        intensities=np.zeros(0, dtype=np.float32),
    )


def _odom(ts, ns: int, pose: np.ndarray, ros1: bool):
    t = ts.types
    yaw = float(pose[2])
    p = t["geometry_msgs/msg/Pose"](
        position=t["geometry_msgs/msg/Point"](
            x=float(pose[0]), y=float(pose[1]), z=0.0
        ),
        orientation=t["geometry_msgs/msg/Quaternion"](
            x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)
        ),
    )
    zero = t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    return t["nav_msgs/msg/Odometry"](
        header=_header(ts, ns, "odom", ros1),
        child_frame_id="base_link",
        pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=p, covariance=np.zeros(36)),
        twist=t["geometry_msgs/msg/TwistWithCovariance"](
            twist=t["geometry_msgs/msg/Twist"](linear=zero, angular=zero),
            covariance=np.zeros(36),
        ),
    )


def _tf_static(writer, ts, serialize, ros1: bool, mount) -> None:
    """``/tf_static``: the laser at ``mount`` (x, y, yaw) on ``base_link``."""
    t = ts.types
    tf_type = "tf2_msgs/msg/TFMessage"
    x, y, yaw = mount
    transform = t["geometry_msgs/msg/TransformStamped"](
        header=_header(ts, START_NS, "base_link", ros1),
        child_frame_id="laser",
        transform=t["geometry_msgs/msg/Transform"](
            translation=t["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.1),
            rotation=t["geometry_msgs/msg/Quaternion"](
                x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)
            ),
        ),
    )
    connection = writer.add_connection("/tf_static", tf_type, typestore=ts)
    message = t[tf_type](transforms=[transform])
    writer.write(connection, START_NS, serialize(message, tf_type))


def _write(
    writer, ts, serialize, ros1: bool, with_odom: bool, mount=(0.0, 0.0, 0.0)
) -> None:
    scan_type = "sensor_msgs/msg/LaserScan"
    odom_type = "nav_msgs/msg/Odometry"
    if mount != (0.0, 0.0, 0.0):
        _tf_static(writer, ts, serialize, ros1, mount)
    scan = writer.add_connection("/scan", scan_type, typestore=ts)
    odom = (
        writer.add_connection("/odom", odom_type, typestore=ts) if with_odom else None
    )
    for k in range(SCANS):
        ns = START_NS + k * PERIOD_NS
        if odom is not None:
            # Odometry at 4x the scan rate, half a scan period off the scans,
            # 2 % long in translation: the replay interpolates it.
            for j in range(4):
                t_ns = ns - PERIOD_NS // 2 + j * PERIOD_NS // 4
                pose = truth(k - 0.5 + j / 4) - truth(0) * [1, 1, 0]
                pose[:2] *= 1.02
                msg = _odom(ts, t_ns, pose, ros1)
                writer.write(odom, t_ns, serialize(msg, odom_type))
        writer.write(scan, ns, serialize(_scan(ts, k, ros1, mount), scan_type))


def _check(out, trajectory: str = "trajectory.tum", mount=(0.0, 0.0, 0.0)) -> None:
    """The trajectory in ``out`` is the true one of the frame at ``mount``."""
    stamps, est = read_tum(out / trajectory)
    frame = np.array([compose(truth(k), np.array(mount)) for k in range(SCANS)])
    assert len(stamps) == SCANS
    assert stamps[0] == START_NS and stamps[-1] == START_NS + (SCANS - 1) * PERIOD_NS
    rel_true = between(frame[0], frame)
    rel_est = between(est[0], est)
    assert np.hypot(*(rel_est[:, :2] - rel_true[:, :2]).T).max() < 0.05
    assert np.degrees(np.abs(rel_est[:, 2] - rel_true[:, 2])).max() < 1.0
    assert (out / "map.yaml").exists() and (out / "map.pgm").exists()


def test_ros1_bag_with_odometry_replays_to_the_true_trajectory(tmp_path):
    ts = get_typestore(Stores.ROS1_NOETIC)
    bag = tmp_path / "room.bag"
    with Writer1(bag) as writer:
        _write(writer, ts, ts.serialize_ros1, ros1=True, with_odom=True)
    assert is_bag(bag)
    config = tmp_path / "slam.toml"
    config.write_text(
        "[slam]\nlaser_min_dist = 0.13\nlaser_max_dist = 8.0\nmap_size = 256\n"
    )
    argv = ["slam", "replay", str(bag), "--out", str(tmp_path / "out")]
    argv += ["--config", str(config), "--scan-topic", "/scan", "--odom-topic", "/odom"]
    assert main(argv) == 0
    _check(tmp_path / "out")


def test_ros2_bag_without_odometry_replays_to_the_true_trajectory(tmp_path):
    ts = get_typestore(Stores.ROS2_HUMBLE)
    bag = tmp_path / "room_bag"
    with Writer2(bag, version=8) as writer:
        _write(writer, ts, ts.serialize_cdr, ros1=False, with_odom=False)
    assert is_bag(bag) and is_bag(next(bag.glob("*.db3")))
    result = replay_bag(next(bag.glob("*.db3")), CFG, tmp_path / "out")
    assert result.stats.scans == SCANS
    _check(tmp_path / "out")


def test_the_laser_mount_is_read_from_the_bags_tf_static(tmp_path):
    """A laser 0.3 m ahead of the base and turned 10°, said only in
    ``/tf_static``: replayed with no config, the base's trajectory and the
    laser's are both the true ones (range limits from the scans)."""
    ts = get_typestore(Stores.ROS2_HUMBLE)
    bag = tmp_path / "mounted"
    mount = (0.3, 0.05, math.radians(10.0))
    with Writer2(bag, version=8) as writer:
        _write(writer, ts, ts.serialize_cdr, ros1=False, with_odom=True, mount=mount)
    lines = []
    result = replay_bag(bag, None, tmp_path / "out", progress=lines.append)
    assert result.stats.scans == SCANS
    assert any("laser mounted at x 0.3 m" in line for line in lines), lines
    assert any("from 0.13 m to 8 m" in line for line in lines), lines
    _check(tmp_path / "out")
    _check(tmp_path / "out", "trajectory_laser.tum", mount)


def test_a_bag_without_the_named_topic_says_which_topics_it_has(tmp_path):
    ts = get_typestore(Stores.ROS2_HUMBLE)
    bag = tmp_path / "b"
    with Writer2(bag, version=8) as writer:
        _write(writer, ts, ts.serialize_cdr, ros1=False, with_odom=True)
    with pytest.raises(BagError, match=r"no topic '/laser'.*\['/scan'\]"):
        replay_bag(bag, CFG, scan_topic="/laser")
    with pytest.raises(BagError, match="expected /odom to carry sensor_msgs"):
        replay_bag(bag, CFG, scan_topic="/odom")


def test_odometry_is_interpolated_at_the_scan_stamp_across_the_yaw_wrap():
    yaw = np.unwrap([3.1, -3.1])  # 3.1 rad, then 0.083 rad further on
    odom = Odometry(np.array([0, 10]), np.array([[0, 0, yaw[0]], [1, 2, yaw[1]]]))
    mid = odom.at(5)
    assert (mid.x, mid.y) == (0.5, 1.0)
    assert mid.yaw == pytest.approx(
        math.remainder(3.1 + (math.tau - 6.2) / 2, math.tau)
    )
    assert abs(mid.yaw) == pytest.approx(math.pi, abs=1e-9)
    assert odom.at(-1) is None and odom.at(11) is None


@pytest.mark.skipif(
    not (INTEL / "intel.clf.orig.bag").exists(),
    reason=f"no Intel bag at {INTEL} (shared/datasets beside the repo)",
)
def test_the_intel_ros1_bag_reads_as_the_same_scans_as_its_carmen_log():
    """The datasets README: the bag's header stamps are the log's stamps, and
    ``intel.recon.clf.gz`` holds the same data (180 beams, 1° apart)."""
    n = 300
    scans = list(itertools.islice(bag_scans(INTEL / "intel.clf.orig.bag"), n))
    log = read_carmen(INTEL / "intel.recon.clf.gz")
    stamps = np.array([s.stamp_ns for s in scans])
    # The log's stamps are printed to the microsecond.
    assert np.abs(stamps - log.stamps_ns[:n]).max() < 1_000
    ranges = np.array([s.ranges_m for s in scans])
    carmen = log.ranges_m[:n]
    np.testing.assert_array_equal(np.isinf(ranges), np.isinf(carmen))
    ok = np.isfinite(carmen)
    np.testing.assert_allclose(ranges[ok], carmen[ok], atol=1e-5)
    np.testing.assert_allclose(scans[0].angles_rad, log.angles_rad, atol=1e-6)
