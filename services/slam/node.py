"""SLAM: map from each scan and the odometry, publish the map and map→odom.

Inputs: ``scan`` and the odometry as the transform odom→base_link at each
scan's stamp (fusion publishes it), also across the revolution to de-skew the
scan (``deskew``). Outputs: ``slam/pose``, tf map→odom, the
latched ``map`` (cropped to what has been seen, every ``map_pub_period``
seconds). Queryables: ``slam/save_map`` (ROS map_server files),
``slam/reset`` (a new, empty map from the next scan), ``slam/serialize`` (the
whole session to a file, ``services.slam.session``) and ``slam/resume`` (map on
from such a file).
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import msgspec

from mecanav.config import ConfigError, MecanavConfig
from mecanav.deskew import deskewed
from mecanav.geometry import Transform
from mecanav.mapfile import GridMap, MapFileError, MapOrigin, save_map, to_message
from mecanav.robot import Mount
from mecanav.runtime import Call, Node, Sample, Tick, TransformError
from schemas import (
    LaserScan,
    Pose,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
    ResetSlamRequest,
    ResetSlamResponse,
    ResumeSlamRequest,
    ResumeSlamResponse,
    SaveMapRequest,
    SaveMapResponse,
    SerializeSlamRequest,
    SerializeSlamResponse,
)
from schemas.frames import BASE_LINK, MAP, ODOM
from services.slam.config import LaserMount, SlamConfig
from services.slam.core.crop import known_window
from services.slam.core.errors import SlamError
from services.slam.core.pose import Pose2D
from services.slam.core.slam import Slam
from services.slam.session import SessionError, load_session, save_session

log = logging.getLogger(__name__)

# Scans older than this behind the newest are skipped, not queued up.
MAX_SCAN_LAG_S = 0.5


def slam_config(config: MecanavConfig) -> SlamConfig:
    """``[slam]`` with the laser mount of the robot description.

    ``[slam.laser]`` exists for logs without a robot description (the
    datasets); on a robot the mount is ``[robot.laser]``'s alone.
    """
    cfg: SlamConfig = config.slam
    if cfg.laser != LaserMount():
        raise ConfigError(
            "slam.laser: the laser's mount is [robot.laser] on a robot; "
            "remove [slam.laser] (it is for replaying logs)"
        )
    laser = config.robot.laser
    return msgspec.structs.replace(
        cfg, laser=LaserMount(x_m=laser.x, y_m=laser.y, yaw_rad=laser.yaw)
    )


def run(config: MecanavConfig, node: Node) -> None:
    """Map until stopped."""
    cfg = slam_config(config)
    keys = node.keys
    transforms = node.transforms()
    mapping = Mapping(Slam(cfg), cfg, config.robot.laser)
    for event in node.inputs(
        keys.scan,
        keys.save_map,
        keys.slam_reset,
        keys.slam_serialize,
        keys.slam_resume,
        tick_s=cfg.map_pub_period,
    ):
        match event:
            case Sample(message=LaserScan() as scan):
                mapping.add(node, transforms, scan)
            case Tick(now_ns=now_ns):
                grid = mapping.grid(now_ns)
                if grid is not None:
                    node.publish(keys.map, grid)
            case Call(request=SaveMapRequest() as request):
                event.reply(mapping.save(Path(request.path)))
            case Call(request=ResetSlamRequest()):
                event.reply(mapping.reset())
            case Call(request=SerializeSlamRequest() as request):
                event.reply(mapping.serialize(Path(request.path)))
            case Call(request=ResumeSlamRequest() as request):
                event.reply(mapping.resume(Path(request.path), request.keep_odometry))
                grid = mapping.grid(node.clock.now_ns())
                if grid is not None:
                    node.publish(keys.map, grid)
    log.info("stopped after %s", mapping.slam.stats())


class Mapping:
    """The SLAM core and what the node keeps beside it."""

    def __init__(self, slam: Slam, cfg: SlamConfig, laser: Mount) -> None:
        self.slam = slam
        self.cfg = cfg
        self.laser = laser
        self.newest_scan_ns = 0
        self.skipped = 0
        self.without_odometry = 0
        self.scans = 0

    def reset(self) -> ResetSlamResponse:
        """Drop the graph and the map: the next scan starts a new map."""
        dropped = self.slam.stats().scans
        self.slam = Slam(self.cfg)
        self.newest_scan_ns = 0
        self.scans = 0
        log.info("reset: %d scans dropped, the next scan starts a new map", dropped)
        return ResetSlamResponse(scans_dropped=dropped)

    def serialize(self, path: Path) -> SerializeSlamResponse:
        """Write the whole session to ``path`` atomically; errors become codes."""
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            size = save_session(path, self.slam, self.cfg, self.newest_scan_ns)
        except OSError as err:
            return SerializeSlamResponse(
                ok=False, error_code="SaveFailed", error=f"{path}: {err}"
            )
        stats = self.slam.stats()
        log.info("session saved: %s (%d bytes, %d scans)", path, size, stats.scans)
        return SerializeSlamResponse(
            path=str(path),
            size_bytes=size,
            scans=stats.scans,
            keyframes=stats.keyframes,
        )

    def resume(self, path: Path, keep_odometry: bool) -> ResumeSlamResponse:
        """Replace the session with the one in ``path``; on error keep the current.

        Without ``keep_odometry`` the next scan is predicted at the saved pose
        (a restarted base counts odometry from zero in a new frame)."""
        try:
            session = load_session(path, self.cfg)
        except OSError as err:
            return ResumeSlamResponse(
                ok=False, error_code="ReadFailed", error=f"{path}: {err}"
            )
        except SessionError as err:
            return ResumeSlamResponse(ok=False, error_code="BadSession", error=str(err))
        if not keep_odometry:
            session.slam.forget_odometry()
        self.slam = session.slam
        self.newest_scan_ns = session.newest_scan_ns
        stats = self.slam.stats()
        self.scans = stats.scans
        log.info(
            "resumed %s: %d scans, %d keyframes", path, stats.scans, stats.keyframes
        )
        return ResumeSlamResponse(scans=stats.scans, keyframes=stats.keyframes)

    def add(self, node: Node, transforms, scan: LaserScan) -> None:
        behind_s = (node.clock.now_ns() - scan.stamp_ns) / 1e9
        if scan.stamp_ns <= self.newest_scan_ns or behind_s > MAX_SCAN_LAG_S:
            # Out of order, or the loop fell behind: skip to fresher scans.
            self.skipped += 1
            if self.skipped in (1, 10) or self.skipped % 100 == 0:
                log.warning(
                    "%d scans skipped (this one %.2f s old)", self.skipped, behind_s
                )
            return
        self.newest_scan_ns = scan.stamp_ns
        ranges, angles = scan.ranges_m, scan.angles_rad
        try:
            odom_t = transforms.lookup(ODOM, BASE_LINK, scan.stamp_ns)
            odom = Pose2D(
                float(odom_t.translation[0]), float(odom_t.translation[1]), odom_t.yaw
            )
            if self.cfg.deskew:
                beams = deskewed(
                    scan, transforms, self.laser, scan.stamp_ns, ODOM, BASE_LINK
                )
                ranges, angles = beams.ranges_m, beams.angles_rad
        except TransformError as err:
            odom_t, odom = None, None
            self.without_odometry += 1
            if self.without_odometry in (1, 100) or self.without_odometry % 1000 == 0:
                log.warning(
                    "scan without odometry (%d so far): %s", self.without_odometry, err
                )
        try:
            pose = self.slam.add_scan(scan.stamp_ns, ranges, angles, odom)
        except SlamError as err:
            log.warning("scan at %d ns dropped: %s", scan.stamp_ns, err)
            return
        self.scans += 1
        map_base = Transform.planar(pose.x, pose.y, pose.yaw)
        node.publish(
            node.keys.slam_pose,
            PoseWithCovarianceStamped(
                stamp_ns=scan.stamp_ns,
                frame_id=MAP,
                pose=PoseWithCovariance(pose=Pose.planar(pose.x, pose.y, pose.yaw)),
            ),
        )
        if odom_t is not None:
            node.publish_transform(
                MAP, ODOM, map_base @ odom_t.inverse(), scan.stamp_ns
            )

    def grid(self, now_ns: int):
        """The map so far as a message, cropped to the seen area; None before any."""
        if self.scans == 0:
            return None
        grid = self.slam.grid()
        pad = math.ceil(1.0 / grid.resolution_m)
        window = known_window(grid.cells, pad)
        if window is None:
            return None
        cells = grid.cells[
            window.row0 : window.row0 + window.rows,
            window.col0 : window.col0 + window.cols,
        ]
        return to_message(
            GridMap(
                cells=cells,
                resolution_m=grid.resolution_m,
                origin=MapOrigin(
                    x=grid.origin_x_m + window.col0 * grid.resolution_m,
                    y=grid.origin_y_m + window.row0 * grid.resolution_m,
                ),
            ),
            stamp_ns=now_ns,
            frame_id=MAP,
        )

    def save(self, stem: Path) -> SaveMapResponse:
        """Save the map as ``<stem>.yaml`` + ``<stem>.pgm``; errors become codes."""
        message = self.grid(self.newest_scan_ns)
        if message is None:
            return SaveMapResponse(
                ok=False, error_code="NoMap", error="no scan mapped yet"
            )
        o = message.origin
        try:
            stem.parent.mkdir(parents=True, exist_ok=True)
            yaml_path, image_path = save_map(
                GridMap(
                    cells=message.cells_array,
                    resolution_m=message.resolution_m,
                    origin=MapOrigin(x=o.x, y=o.y, yaw=o.yaw),
                ),
                stem,
            )
        except (OSError, MapFileError) as err:
            return SaveMapResponse(
                ok=False, error_code="SaveFailed", error=f"{stem}: {err}"
            )
        log.info("map saved: %s (%d x %d)", yaml_path, message.width, message.height)
        return SaveMapResponse(yaml_path=str(yaml_path), image_path=str(image_path))
