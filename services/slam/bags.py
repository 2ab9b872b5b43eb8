"""Offline SLAM on ROS 1 and ROS 2 bags, read through the ``rosbags`` package.

``sensor_msgs/LaserScan`` messages are mapped in stamp order; a
``nav_msgs/Odometry`` topic, when there is one, gives each scan's odometry pose
(interpolated at the scan's stamp; scans outside the odometry's time span map
without). A ROS 1 bag is a ``.bag`` file, a ROS 2 bag its folder (or a file in
it). Beams outside the message's ``[range_min, range_max]`` are no returns, as
ROS defines them.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mecanav.benchmark import Progress
from services.slam.bench import ReplayResult, finish
from services.slam.config import SlamConfig
from services.slam.core import Pose2D, Slam

SCAN_TYPE = "sensor_msgs/msg/LaserScan"
ODOM_TYPE = "nav_msgs/msg/Odometry"
NO_ODOMETRY = "none"


class BagError(ValueError):
    """A bag that cannot be replayed: says which bag and why."""


def is_bag(path: Path) -> bool:
    """True for a ROS 1 ``.bag`` file or a ROS 2 bag (its folder or a file in it)."""
    if path.suffix == ".bag":
        return True
    folder = path if path.is_dir() else path.parent
    return path.suffix in ("", ".db3", ".yaml") and (folder / "metadata.yaml").exists()


def bag_root(path: Path) -> Path:
    """What ``rosbags`` opens: the ``.bag`` file or the ROS 2 bag's folder."""
    if path.suffix == ".bag" or path.is_dir():
        return path
    return path.parent


@dataclass(frozen=True, slots=True)
class Odometry:
    """Odometry poses ``xyyaw`` (M, 3), yaw unwrapped, at ``stamps_ns`` (M,) sorted."""

    stamps_ns: np.ndarray
    xyyaw: np.ndarray

    def at(self, stamp_ns: int) -> Pose2D | None:
        """The pose interpolated at ``stamp_ns``; None outside the stamps."""
        t = self.stamps_ns
        if len(t) == 0 or stamp_ns < t[0] or stamp_ns > t[-1]:
            return None
        x, y, yaw = (float(np.interp(stamp_ns, t, self.xyyaw[:, k])) for k in range(3))
        return Pose2D(x, y, math.remainder(yaw, math.tau))


@dataclass(frozen=True, slots=True)
class BagScan:
    """One scan: stamp, ranges (``inf`` = no return) and beam angles."""

    stamp_ns: int
    ranges_m: np.ndarray
    angles_rad: np.ndarray


def _stamp_ns(header, bag_ns: int) -> int:
    stamp = int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
    return stamp if stamp > 0 else bag_ns


def _yaw(q) -> float:
    return math.atan2(
        2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z)
    )


def _pick(connections, msgtype: str, topic: str | None, option: str, where: Path):
    topics = sorted({c.topic for c in connections if c.msgtype == msgtype})
    if topic is None:
        if len(topics) != 1:
            raise BagError(
                f"{where}: expected one {msgtype} topic or {option} TOPIC, "
                f"found {topics or 'none'}"
            )
        topic = topics[0]
    chosen = [c for c in connections if c.topic == topic]
    if not chosen:
        raise BagError(f"{where}: no topic {topic!r}; its {msgtype} topics: {topics}")
    if any(c.msgtype != msgtype for c in chosen):
        raise BagError(
            f"{where}: expected {topic} to carry {msgtype}, got {chosen[0].msgtype}"
        )
    return chosen


def _scans(reader, connections) -> Iterator[BagScan]:
    for connection, bag_ns, raw in reader.messages(connections=connections):
        msg = reader.deserialize(raw, connection.msgtype)
        ranges = np.asarray(msg.ranges, dtype=np.float64)
        with np.errstate(invalid="ignore"):
            bad = ~((ranges >= msg.range_min) & (ranges <= msg.range_max))
        ranges = np.where(bad, np.inf, ranges)
        angles = msg.angle_min + np.arange(len(ranges)) * msg.angle_increment
        yield BagScan(_stamp_ns(msg.header, bag_ns), ranges, angles)


def bag_scans(path: Path, scan_topic: str | None = None) -> Iterator[BagScan]:
    """The scans of a bag in file order (``scan_topic``: default the only one)."""
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import Stores, get_typestore

    root = bag_root(Path(path))
    try:
        with AnyReader(
            [root], default_typestore=get_typestore(Stores.ROS2_HUMBLE)
        ) as reader:
            conns = _pick(
                reader.connections, SCAN_TYPE, scan_topic, "--scan-topic", root
            )
            yield from _scans(reader, conns)
    except AnyReaderError as err:
        raise BagError(f"{root}: {err}") from err


def _odometry(reader, connections) -> Odometry:
    stamps: list[int] = []
    poses: list[tuple[float, float, float]] = []
    for connection, bag_ns, raw in reader.messages(connections=connections):
        msg = reader.deserialize(raw, connection.msgtype)
        p = msg.pose.pose
        stamps.append(_stamp_ns(msg.header, bag_ns))
        poses.append((float(p.position.x), float(p.position.y), _yaw(p.orientation)))
    order = np.argsort(stamps, kind="stable")
    xyyaw = np.array(poses, dtype=np.float64).reshape(-1, 3)[order]
    xyyaw[:, 2] = np.unwrap(xyyaw[:, 2])
    return Odometry(np.array(stamps, dtype=np.int64)[order], xyyaw)


def _odometry_connections(connections, odom_topic: str | None, where: Path):
    if odom_topic == NO_ODOMETRY:
        return []
    if odom_topic is None:
        topics = {c.topic for c in connections if c.msgtype == ODOM_TYPE}
        if len(topics) != 1:
            return []
    return _pick(connections, ODOM_TYPE, odom_topic, "--odom-topic", where)


@dataclass(frozen=True, slots=True)
class Span:
    """First and last stamp mapped, ns (None when nothing was)."""

    first_ns: int | None
    last_ns: int | None


def _map(reader, slam: Slam, scans, odom: Odometry, progress, name: str) -> Span:
    """Feed every scan with an increasing stamp to ``slam``."""
    first_ns = last_ns = None
    count = skipped = 0
    for scan in _scans(reader, scans):
        if last_ns is not None and scan.stamp_ns <= last_ns:
            skipped += 1
            continue
        slam.add_scan(
            scan.stamp_ns, scan.ranges_m, scan.angles_rad, odom.at(scan.stamp_ns)
        )
        first_ns = scan.stamp_ns if first_ns is None else first_ns
        last_ns = scan.stamp_ns
        count += 1
        if progress is not None and count % 1000 == 0:
            progress(f"{name}: {count} scans")
    if progress is not None and skipped:
        progress(f"{name}: {skipped} scans skipped (stamp not increasing)")
    return Span(first_ns, last_ns)


def replay_bag(
    path: Path,
    cfg: SlamConfig,
    out_dir: Path | None = None,
    scan_topic: str | None = None,
    odom_topic: str | None = None,
    progress: Progress | None = None,
) -> ReplayResult:
    """Map a bag's scans; with ``out_dir`` write the map and trajectory there.

    ``scan_topic`` defaults to the bag's only LaserScan topic; ``odom_topic``
    to its only Odometry topic if it has exactly one, else none;
    ``NO_ODOMETRY`` maps without odometry. Scans whose stamp does not
    increase are skipped.
    """
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import Stores, get_typestore

    root = bag_root(Path(path))
    slam = Slam(cfg)
    started = time.perf_counter()
    try:
        with AnyReader(
            [root], default_typestore=get_typestore(Stores.ROS2_HUMBLE)
        ) as reader:
            conns = reader.connections
            scans = _pick(conns, SCAN_TYPE, scan_topic, "--scan-topic", root)
            odom = Odometry(np.zeros(0, np.int64), np.zeros((0, 3)))
            chosen = _odometry_connections(conns, odom_topic, root)
            if chosen:
                odom = _odometry(reader, chosen)
            span = _map(reader, slam, scans, odom, progress, root.name)
    except AnyReaderError as err:
        raise BagError(f"{root}: {err}") from err
    if span.first_ns is None:
        raise BagError(f"{root}: the scan topic holds no message")
    slam.optimize()
    duration_s = (span.last_ns - span.first_ns) / 1e9
    return finish(slam, time.perf_counter() - started, duration_s, out_dir)
