"""Offline SLAM on a mecanav recording (``mecanav record`` MCAP files).

The recording's ``scan`` messages are mapped with the odometry its
``tf/odom/base_link`` transforms give at each scan's stamp (plus the fitted
delay of the odometry), as the live node does; the laser mount is the robot
description's.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from mecanav.config import MecanavConfig
from mecanav.runtime import TransformBuffer, TransformError
from mecanav.tools.record import read_messages
from schemas import LaserScan, TransformStamped
from schemas.frames import BASE_LINK, ODOM
from services.slam.core.pose import Pose2D
from services.slam.core.slam import Slam
from services.slam.node import slam_config
from services.slam.replay import ReplayResult, finish


def replay_recording(
    path: Path, config: MecanavConfig, out_dir: Path | None = None
) -> ReplayResult:
    """Map ``path``'s scans; with ``out_dir`` write the map and trajectory there."""
    slam = Slam(slam_config(config))
    transforms = TransformBuffer(cache_s=60.0)
    first_ns = last_ns = None
    scan_ms: list[float] = []
    started = time.perf_counter()
    for recorded in read_messages(path):
        message = recorded.message
        if isinstance(message, TransformStamped):
            transforms.add(message, static="/tf_static/" in recorded.key)
        elif isinstance(message, LaserScan):
            at_ns = message.stamp_ns + slam.odometry_offset_ns
            try:
                odom_t = transforms.lookup(ODOM, BASE_LINK, at_ns)
                odom = Pose2D(
                    float(odom_t.translation[0]),
                    float(odom_t.translation[1]),
                    odom_t.yaw,
                )
            except TransformError:
                odom = None
            t0 = time.perf_counter()
            slam.add_scan(message.stamp_ns, message.ranges_m, message.angles_rad, odom)
            scan_ms.append((time.perf_counter() - t0) * 1e3)
            first_ns = message.stamp_ns if first_ns is None else first_ns
            last_ns = message.stamp_ns
    if first_ns is None:
        raise ValueError(f"{path}: the recording holds no scan")
    slam.optimize()
    return finish(
        slam,
        time.perf_counter() - started,
        (last_ns - first_ns) / 1e9,
        np.array(scan_ms),
        out_dir,
    )
