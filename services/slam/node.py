"""SLAM: map from each scan and the odometry, publish the map and map→odom.

Inputs: ``scan`` and the odometry as the transform odom→base_link at each
scan's stamp (fusion publishes it; looked up later by the odometry's delay
once the SLAM has fitted it), also across the revolution to de-skew the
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
from pathlib import Path, PurePosixPath

import msgspec

from mecanav.config import ConfigError, MecanavConfig
from mecanav.deskew import ScanIntake
from mecanav.geometry import Transform
from mecanav.mapfile import GridMap, MapFileError, MapOrigin, save_map, to_message
from mecanav.robot import Mount
from mecanav.runtime import Call, Node, Sample, Tick
from mecanav.runtime.tf import UnknownFrame
from mecanav.runtime.waiting import WaitingScans
from schemas import (
    Diagnostics,
    Hypothesis,
    LaserScan,
    Localization,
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
from schemas.geometry import Pose2D
from services.slam.config import LaserMount, SlamConfig
from services.slam.core.crop import known_window
from services.slam.core.errors import SlamError
from services.slam.core.slam import Slam
from services.slam.session import SessionError, load_session, save_session

log = logging.getLogger(__name__)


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


def scan_intake(cfg: SlamConfig, laser: Mount) -> ScanIntake:
    """Scans as SLAM maps them, live or replayed: from their stamp."""
    return ScanIntake(laser, cfg.deskew, "stamp")


def run(config: MecanavConfig, node: Node) -> None:
    """Map until stopped."""
    cfg = slam_config(config)
    keys = node.keys
    # The odometry at each scan's own stamp, never the newest one held: a
    # scan placed with odometry from another instant puts its walls off.
    transforms = node.transforms(tolerance_s=0.0)
    mapping = Mapping(Slam(cfg), cfg, config.robot.laser)
    waiting = WaitingScans(cfg.odometry_wait_s)
    files = FilesDir(cfg.files_dir)
    next_map_ns = 0

    def odometry(scan: LaserScan) -> Transform | None:
        # At the scan's stamp on the odometry's clock: the fitted delay added.
        at_ns = scan.stamp_ns + mapping.slam.odometry_offset_ns
        try:
            return transforms.lookup(ODOM, BASE_LINK, at_ns)
        except UnknownFrame:
            return None  # no odometry at all (yet): nothing to wait for

    def map_ready() -> None:
        """Map, in order, every waiting scan whose odometry came or expired."""
        for ready, odom in waiting.ready(odometry):
            mapping.add(node, transforms, ready, odom)

    for event in node.inputs(
        keys.scan,
        keys.save_map,
        keys.slam_reset,
        keys.slam_serialize,
        keys.slam_resume,
        tick_s=cfg.scan_retry_s,
    ):
        match event:
            case Sample(message=LaserScan() as scan):
                if mapping.arrived(node.clock.now_ns(), scan):
                    waiting.add(scan)
                map_ready()
            case Tick(now_ns=now_ns):
                map_ready()
                if now_ns >= next_map_ns:
                    next_map_ns = now_ns + round(cfg.map_pub_period * 1e9)
                    grid = mapping.grid(now_ns)
                    if grid is not None:
                        node.publish(keys.map, grid)
                    node.publish(keys.status("slam"), mapping.status(now_ns, waiting))
            case Call(request=SaveMapRequest() as request):
                event.reply(files.on(request.path, mapping.save, SaveMapResponse))
            case Call(request=ResetSlamRequest()):
                waiting.scans.clear()
                event.reply(mapping.reset())
            case Call(request=SerializeSlamRequest() as request):
                event.reply(
                    files.on(request.path, mapping.serialize, SerializeSlamResponse)
                )
            case Call(request=ResumeSlamRequest() as request):
                waiting.scans.clear()
                event.reply(
                    files.on(
                        request.path,
                        lambda path: mapping.resume(path, request.keep_odometry),
                        ResumeSlamResponse,
                    )
                )
                grid = mapping.grid(node.clock.now_ns())
                if grid is not None:
                    node.publish(keys.map, grid)
    log.info("stopped after %s", mapping.slam.stats())


class FilesDir:
    """The folder a request's file path is relative to; nothing outside it
    is read or written."""

    def __init__(self, folder: str) -> None:
        self.root = Path(folder).absolute()

    def on(self, text: str, act, response):
        """``act`` on the request's file path inside the folder, or
        ``response`` refusing one that names no file there (``""``, ``"."``,
        a NUL byte, an absolute path, ``..``): the service goes on."""
        path = PurePosixPath(text)
        names_a_file = (
            text and "\0" not in text and path.name not in ("", "..")
            and not text.endswith("/")
        )  # fmt: skip
        if not names_a_file:
            return self._refuse(response, f"expected a file path, got {text!r}")
        if path.is_absolute() or ".." in path.parts:
            return self._refuse(
                response,
                f"expected a path inside {self.root} ([slam] files_dir), relative "
                f"and without '..', got {text!r}",
            )
        return act(self.root / path)

    @staticmethod
    def _refuse(response, why: str):
        return response(ok=False, error_code="BadPath", error=why)


class Mapping:
    """The SLAM core and what the node keeps beside it."""

    def __init__(self, slam: Slam, cfg: SlamConfig, laser: Mount) -> None:
        self.slam = slam
        self.cfg = cfg
        self.intake = scan_intake(cfg, laser)
        self.newest_scan_ns = 0
        self.skipped = 0
        self.without_odometry = 0
        self.scans = 0
        self.lag_s = 0.0
        self._reported = (0, 0)  # skipped, without_odometry at the last status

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

    def arrived(self, now_ns: int, scan: LaserScan) -> bool:
        """Whether ``scan`` is to be mapped: not out of order, and not so far
        behind the clock that the node should skip to fresher scans."""
        behind_s = (now_ns - scan.stamp_ns) / 1e9
        if scan.stamp_ns > self.newest_scan_ns and behind_s <= self.cfg.max_scan_lag_s:
            self.newest_scan_ns = scan.stamp_ns
            return True
        self.skipped += 1
        if self.skipped in (1, 10) or self.skipped % 100 == 0:
            log.warning(
                "%d scans skipped (this one %.2f s old)", self.skipped, behind_s
            )
        return False

    def add(
        self, node: Node, transforms, scan: LaserScan, odom_t: Transform | None
    ) -> None:
        """Map ``scan`` with ``odom_t``, the odometry at its stamp (None: none)."""
        self.lag_s = (node.clock.now_ns() - scan.stamp_ns) / 1e9
        beams = self.intake.beams(transforms, scan)
        odom = None
        if odom_t is not None:
            odom = odom_t.pose2()
        else:
            self.without_odometry += 1
            if self.without_odometry in (1, 100) or self.without_odometry % 1000 == 0:
                log.warning(
                    "scan without odometry at its stamp (%d so far)",
                    self.without_odometry,
                )
        try:
            pose = self.slam.add_scan(
                scan.stamp_ns, beams.ranges_m, beams.angles_rad, odom
            )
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
            # The map is built from these scans: the pose on it is the
            # mapping's own, converged by construction.
            node.publish(
                node.keys.localization,
                Localization(
                    stamp_ns=scan.stamp_ns,
                    frame_id=MAP,
                    source="slam",
                    state="converged",
                    hypotheses=[
                        Hypothesis(
                            pose=Pose2D(x=pose.x, y=pose.y, yaw=pose.yaw),
                            weight=1.0,
                        )
                    ],
                    fit=math.nan,
                    message="mapping",
                ),
            )

    def status(self, now_ns: int, waiting: WaitingScans) -> Diagnostics:
        """``status/slam``: "behind" while scans are skipped, "no odometry"
        while scans are mapped without it, since the last status."""
        skipped = self.skipped - self._reported[0]
        blind = self.without_odometry - self._reported[1]
        stats = self.slam.stats()
        self._reported = (self.skipped, self.without_odometry)
        if skipped:
            message = f"behind: {skipped} scans skipped (last {self.lag_s:.2f} s late)"
        elif blind:
            message = f"{blind} scans mapped without odometry at their stamp"
        else:
            message = "mapping" if self.scans else "waiting for scans"
        return Diagnostics(
            stamp_ns=now_ns,
            service="slam",
            level="warn" if skipped or blind else "ok",
            message=message,
            values={
                "scans": float(self.scans),
                "skipped": float(self.skipped),
                "without_odometry": float(self.without_odometry),
                "odometry_expired": float(waiting.expired),
                "waiting": float(len(waiting.scans)),
                "lag_s": self.lag_s,
                "odometry_delay_s": self.slam.odometry_offset_ns / 1e9,
                "odometry_overruled": float(stats.odometry_overruled),
                "loop_closures": float(stats.loop_closures_active),
                "loop_closures_off": float(
                    stats.loop_closures - stats.loop_closures_active
                ),
            },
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
