"""Offline SLAM on ROS 1 and ROS 2 bags, read through the ``rosbags`` package.

``sensor_msgs/LaserScan`` messages are mapped in stamp order; a
``nav_msgs/Odometry`` topic, when there is one, gives each scan's odometry pose
(interpolated at the scan's stamp; scans outside the odometry's time span map
without). A ROS 1 bag is a ``.bag`` file, a ROS 2 bag its folder (or a file in
it). Beams outside the message's ``[range_min, range_max]`` are no returns, as
ROS defines them.

What the bag says wins over the config: the laser's mounting on the base
from ``/tf_static`` (or ``/tf``) when the bag has it, and, when no config is
given, the mapped range from the scans' own ``range_min`` / ``range_max``
(at most ``MAPPING_RANGE_M``).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import msgspec
import numpy as np

from mecanav.benchmark import Progress
from mecanav.se2 import compose
from services.slam.config import LaserMount, SlamConfig
from services.slam.core import Slam
from services.slam.datasets import Odometry
from services.slam.replay import MAPPING_RANGE_M, ReplayResult, Scan, map_log

SCAN_TYPE = "sensor_msgs/msg/LaserScan"
ODOM_TYPE = "nav_msgs/msg/Odometry"
TF_TYPE = "tf2_msgs/msg/TFMessage"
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


def _scans(reader, connections) -> Iterator[Scan]:
    for connection, bag_ns, raw in reader.messages(connections=connections):
        msg = reader.deserialize(raw, connection.msgtype)
        ranges = np.asarray(msg.ranges, dtype=np.float64)
        with np.errstate(invalid="ignore"):
            bad = ~((ranges >= msg.range_min) & (ranges <= msg.range_max))
        ranges = np.where(bad, np.inf, ranges)
        angles = msg.angle_min + np.arange(len(ranges)) * msg.angle_increment
        yield Scan(_stamp_ns(msg.header, bag_ns), ranges, angles)


def bag_scans(path: Path, scan_topic: str | None = None) -> Iterator[Scan]:
    """The scans of a bag in file order (``scan_topic``: default the only one)."""
    root = bag_root(Path(path))
    with _reader(root) as reader:
        conns = _pick(reader.connections, SCAN_TYPE, scan_topic, "--scan-topic", root)
        yield from _scans(reader, conns)


@contextmanager
def _reader(root: Path):
    """An open ``rosbags`` reader of ``root``; a file that is no bag (random
    bytes, a cut header) and rosbags' own errors become a ``BagError``."""
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import Stores, get_typestore

    reader = AnyReader([root], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
    try:
        reader.open()
    except (AnyReaderError, ValueError, EOFError, struct.error) as err:
        raise BagError(f"{root}: not a readable ROS bag: {err}") from err
    try:
        yield reader
    except AnyReaderError as err:
        raise BagError(f"{root}: {err}") from err
    finally:
        reader.close()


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
class BagLog:
    """An opened bag: the config with what it says, its scans (read as they
    are iterated, inside :func:`open_bag`'s block) and its odometry."""

    cfg: SlamConfig
    scans: Iterator[Scan]
    odometry: Odometry


@contextmanager
def open_bag(
    path: Path,
    cfg: SlamConfig | None = None,
    scan_topic: str | None = None,
    odom_topic: str | None = None,
    progress: Progress | None = None,
) -> Iterator[BagLog]:
    """Open a bag for mapping; see :func:`replay_bag` for the arguments."""
    root = bag_root(Path(path))
    say = progress or (lambda line: None)
    with _reader(root) as reader:
        conns = reader.connections
        scans = _pick(conns, SCAN_TYPE, scan_topic, "--scan-topic", root)
        odom = Odometry.none()
        chosen = _odometry_connections(conns, odom_topic, root)
        if chosen:
            odom = _odometry(reader, chosen)
        first = next(_messages(reader, scans), None)
        if first is None:
            raise BagError(f"{root}: the scan topic holds no message")
        base = _base_frame(reader, chosen)
        mount = _mount(reader, first.header.frame_id, base)
        cfg = _log_config(cfg, first, mount, base, root.name, say)
        yield BagLog(cfg, _scans(reader, scans), odom)


def replay_bag(
    path: Path,
    cfg: SlamConfig | None = None,
    out_dir: Path | None = None,
    scan_topic: str | None = None,
    odom_topic: str | None = None,
    progress: Progress | None = None,
) -> ReplayResult:
    """Map a bag's scans; with ``out_dir`` write the map and trajectories there.

    ``cfg`` None: the defaults, with the range the scans say they have.
    ``scan_topic`` defaults to the bag's only LaserScan topic; ``odom_topic``
    to its only Odometry topic if it has exactly one, else none;
    ``NO_ODOMETRY`` maps without odometry. Scans whose stamp does not
    increase are skipped.
    """
    name = bag_root(Path(path)).name
    with open_bag(path, cfg, scan_topic, odom_topic, progress) as log:
        return map_log(Slam(log.cfg), log.scans, log.odometry, out_dir, progress, name)


def _messages(reader, connections):
    """The messages of ``connections`` (none for none: rosbags reads every
    connection when given an empty list)."""
    if not connections:
        return
    for connection, _, raw in reader.messages(connections=connections):
        yield reader.deserialize(raw, connection.msgtype)


def _base_frame(reader, odom_connections) -> str:
    """The odometry's child frame (the base), or ``base_link`` without one."""
    for msg in _messages(reader, odom_connections):
        return msg.child_frame_id or "base_link"
    return "base_link"


def _mount(reader, laser_frame: str, base_frame: str) -> LaserMount | None:
    """The laser's planar pose in the base from the bag's transforms (static
    first, then the first ``/tf`` that names a link), None if they do not
    link the two frames."""
    parents: dict[str, tuple[str, np.ndarray]] = {}
    tf = [c for c in reader.connections if c.msgtype == TF_TYPE]
    static = [c for c in tf if c.topic == "/tf_static"]
    dynamic = [c for c in tf if c.topic != "/tf_static"]
    for connections in (static, dynamic):
        for msg in _messages(reader, connections):
            for t in msg.transforms:
                child = t.child_frame_id.lstrip("/")
                if child not in parents:
                    p = t.transform.translation
                    parents[child] = (
                        t.header.frame_id.lstrip("/"),
                        np.array([p.x, p.y, _yaw(t.transform.rotation)], float),
                    )
            if laser_frame.lstrip("/") in parents:
                break
    laser = np.zeros(3)  # the laser in ``frame``
    frame = laser_frame.lstrip("/")
    base = base_frame.lstrip("/")
    for _ in range(len(parents) + 1):
        if frame == base:
            x, y, yaw = map(float, laser)
            return LaserMount(x_m=x, y_m=y, yaw_rad=yaw)
        if frame not in parents:
            return None
        frame, in_parent = parents[frame]
        laser = compose(in_parent, laser)
    return None


def _log_config(
    cfg: SlamConfig | None, first, mount: LaserMount | None, base: str, name: str, say
) -> SlamConfig:
    """The config, with what the bag says where it says it."""
    if cfg is None:
        low = max(float(first.range_min), 0.0)
        high = min(float(first.range_max), MAPPING_RANGE_M)
        cfg = SlamConfig(laser_min_dist=low, laser_max_dist=max(high, low + 0.1))
        say(f"{name}: beams mapped from {low:g} m to {high:g} m (the scans' range)")
    if mount is None:
        say(
            f"{name}: no transform from {first.header.frame_id!r} to {base!r} in "
            f"the bag; the laser's mount is the config's {cfg.laser}"
        )
        return cfg
    if mount != cfg.laser:
        say(
            f"{name}: laser mounted at x {mount.x_m:g} m, y {mount.y_m:g} m, "
            f"yaw {math.degrees(mount.yaw_rad):g}° on {base!r} (the bag's "
            "transforms)"
        )
    return msgspec.structs.replace(cfg, laser=mount)
