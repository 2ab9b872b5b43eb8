"""Offline SLAM on a mecanav recording (``mecanav record`` MCAP files).

The recording's ``scan`` messages are mapped with the odometry its
``tf/odom/base_link`` transforms give at each scan's stamp (plus the fitted
delay of the odometry), as the live node does; the laser mount is the robot
description's.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from mecanav.config import MecanavConfig
from mecanav.runtime import TransformBuffer, TransformError
from mecanav.se2 import Pose2
from mecanav.tools.record import read_messages
from schemas import LaserScan, TransformStamped
from schemas.frames import BASE_LINK, ODOM
from services.slam.core.slam import Slam
from services.slam.node import slam_config
from services.slam.replay import ReplayResult, Scan, map_log


def replay_recording(
    path: Path, config: MecanavConfig, out_dir: Path | None = None
) -> ReplayResult:
    """Map ``path``'s scans; with ``out_dir`` write the map and trajectory there."""
    transforms = TransformBuffer(cache_s=60.0)

    def scans() -> Iterator[Scan]:
        """The recording's scans, its transforms taken in on the way."""
        for recorded in read_messages(path):
            message = recorded.message
            if isinstance(message, TransformStamped):
                transforms.add(message, static="/tf_static/" in recorded.key)
            elif isinstance(message, LaserScan):
                yield Scan(message.stamp_ns, message.ranges_m, message.angles_rad)

    slam = Slam(slam_config(config))
    odometry = RecordedOdometry(transforms)
    return map_log(slam, scans(), odometry, out_dir, None, str(path))


class RecordedOdometry:
    """The recording's odom→base_link as :func:`feed` looks odometry up."""

    def __init__(self, transforms: TransformBuffer) -> None:
        self.transforms = transforms

    def at(self, stamp_ns: int) -> Pose2 | None:
        try:
            odom = self.transforms.lookup(ODOM, BASE_LINK, stamp_ns)
        except TransformError:
            return None
        return Pose2(float(odom.translation[0]), float(odom.translation[1]), odom.yaw)
