"""Offline SLAM on a mecanav recording (``mecanav record`` MCAP files).

The recording's ``scan`` messages are mapped as the live node maps them: each
taken in by the same :class:`~mecanav.deskew.ScanIntake` (de-skewed with the
odometry across its revolution when ``[slam] deskew`` is on), with the
odometry its ``tf/odom/base_link`` transforms give at the scan's stamp (plus
the fitted delay of the odometry); the laser mount is the robot description's.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from pathlib import Path

from mecanav.config import MecanavConfig
from mecanav.deskew import knot_stamps_ns
from mecanav.runtime import TransformBuffer, TransformError
from mecanav.se2 import Pose2
from mecanav.tools.record import read_messages
from schemas import LaserScan, TransformStamped
from schemas.frames import BASE_LINK, ODOM
from services.slam.core.slam import Slam
from services.slam.node import scan_intake, slam_config
from services.slam.replay import ReplayResult, Scan, map_log


def replay_recording(
    path: Path, config: MecanavConfig, out_dir: Path | None = None
) -> ReplayResult:
    """Map ``path``'s scans; with ``out_dir`` write the map and trajectory there."""
    cfg = slam_config(config)
    intake = scan_intake(cfg, config.robot.laser)
    transforms = TransformBuffer(cache_s=60.0)

    def taken_in(scan: LaserScan) -> Scan:
        beams = intake.beams(transforms, scan)
        return Scan(scan.stamp_ns, beams.ranges_m, beams.angles_rad)

    def scans() -> Iterator[Scan]:
        """The recording's scans, each once the odometry across its
        revolution has been read (as the live node waits for it), the
        transforms taken in on the way."""
        # Each waiting scan with the stamp of its last beam.
        waiting: deque[tuple[int, LaserScan]] = deque()
        for recorded in read_messages(path):
            message = recorded.message
            if isinstance(message, LaserScan):
                waiting.append((int(knot_stamps_ns(message)[-1]), message))
            elif isinstance(message, TransformStamped):
                transforms.add(message, static="/tf_static/" in recorded.key)
                newest_ns = transforms.newest_stamp_ns(BASE_LINK)
                while waiting and newest_ns is not None and newest_ns >= waiting[0][0]:
                    yield taken_in(waiting.popleft()[1])
        while waiting:  # the recording ended before their odometry
            yield taken_in(waiting.popleft()[1])

    slam = Slam(cfg)
    return map_log(
        slam, scans(), RecordedOdometry(transforms), out_dir, None, str(path)
    )


class RecordedOdometry:
    """The recording's odom→base_link as :func:`feed` looks odometry up."""

    def __init__(self, transforms: TransformBuffer) -> None:
        self.transforms = transforms

    def at(self, stamp_ns: int) -> Pose2 | None:
        try:
            return self.transforms.lookup(ODOM, BASE_LINK, stamp_ns).pose2()
        except TransformError:
            return None
