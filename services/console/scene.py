"""What the console knows of the robot now, and the live frame it makes of it.

Node side (reads the transform buffer and receive times); the maths is in
``core``. Each message's display form is computed once, when it arrives.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import msgspec

from mecanav.geometry import Transform
from mecanav.robot import RobotDescription
from mecanav.runtime import TransformBuffer, TransformError
from schemas import (
    Keys,
    LaserScan,
    Message,
    NavStatus,
    Odometry,
    ParticleCloud,
    Path,
    Pose2D,
    PoseWithCovarianceStamped,
    WheelState,
    frames,
)
from services.console.config import ConsoleConfig
from services.console.core import (
    LiveFrame,
    PoseView,
    base_view,
    evenly,
    flat_points,
    nav_view,
    pose_view,
    project_scan,
)
from services.console.core.views import converged

log = logging.getLogger(__name__)


@dataclass
class _Held:
    message: Message
    received_s: float


def _pose2d(transform: Transform) -> Pose2D:
    t = transform.translation
    return Pose2D(x=float(t[0]), y=float(t[1]), yaw=transform.yaw)


def _transform(pose: Pose2D) -> Transform:
    return Transform.planar(pose.x, pose.y, pose.yaw)


class Scene:
    """The latest of each input, turned into ``LiveFrame``s on demand."""

    def __init__(
        self,
        keys: Keys,
        config: ConsoleConfig,
        robot: RobotDescription,
        transforms: TransformBuffer,
    ) -> None:
        self._keys = keys
        self._config = config
        self._transforms = transforms
        m = robot.laser
        self._laser_mount = Pose2D(x=m.x, y=m.y, yaw=m.yaw)
        self._held: dict[str, _Held] = {}
        self._cached: dict[str, list[float]] = {}
        self.alive: list[str] | None = None
        self.teleop = False
        self.goal: PoseView | None = None

    def topics(self) -> list:
        k = self._keys
        return [
            k.scan,
            k.odom,
            k.amcl_pose,
            k.slam_pose,
            k.amcl_particles,
            k.plan,
            k.local_plan,
            k.nav_status,
            k.base_state,
        ]

    def take(self, key: str, message: Message) -> None:
        self._held[key] = _Held(message, time.monotonic())
        self._cached.pop(key, None)
        match message:
            case Path():
                rows = evenly(message.poses_array, self._config.path_max_points)
                self._cached[key] = flat_points(rows, 2)
            case ParticleCloud():
                rows = evenly(message.poses_array, self._config.particles_max)
                self._cached[key] = flat_points(rows, 3)
            case NavStatus() if message.goal_id:
                g = message.goal.to_2d()
                self.goal = PoseView(x=g.x, y=g.y, yaw=g.yaw, source="nav")

    def _fresh(self, key: str) -> Message | None:
        held = self._held.get(key)
        if held is None:
            return None
        if time.monotonic() - held.received_s > self._config.pose_timeout_s:
            return None
        return held.message

    def robot(self, now_ns: int) -> PoseView | None:
        """The best pose at hand, as rviz would draw the robot.

        First the transform tree's map→base_link (the localizer's last
        correction carried forward by odometry), at the newest odometry's
        stamp or ``now_ns``; then the newest AMCL or SLAM estimate; then bare
        odometry in the odom frame. The spread is AMCL's (or SLAM's) last one.
        """
        k = self._keys
        spread: PoseView | None = None
        for key, source in ((k.amcl_pose.expr, "amcl"), (k.slam_pose.expr, "slam")):
            held = self._held.get(key)
            if held is not None and isinstance(held.message, PoseWithCovarianceStamped):
                spread = pose_view(held.message, source)
                break
        odom = self._fresh(k.odom.expr)
        stamp_ns = odom.stamp_ns if isinstance(odom, Odometry) else now_ns
        try:
            base = _pose2d(
                self._transforms.lookup(frames.MAP, frames.BASE_LINK, stamp_ns)
            )
        except TransformError:
            base = None
        if base is not None:
            return PoseView(
                x=base.x,
                y=base.y,
                yaw=base.yaw,
                source="tf",
                std_xy_m=spread.std_xy_m if spread else None,
                std_yaw_rad=spread.std_yaw_rad if spread else None,
            )
        for key, source in ((k.amcl_pose.expr, "amcl"), (k.slam_pose.expr, "slam")):
            estimate = self._fresh(key)
            if isinstance(estimate, PoseWithCovarianceStamped):
                return pose_view(estimate, source)
        if isinstance(odom, Odometry):
            p = odom.pose.pose.to_2d()
            return PoseView(x=p.x, y=p.y, yaw=p.yaw, frame=frames.ODOM, source="odom")
        return None

    def _laser_pose(self, scan: LaserScan, robot: PoseView) -> Pose2D:
        """The laser in the robot's display frame at the scan's time: from the
        transform tree, else the robot's pose and the laser's mount.
        """
        frame = scan.frame_id or frames.LASER
        try:
            return _pose2d(self._transforms.lookup(robot.frame, frame, scan.stamp_ns))
        except TransformError:
            pass
        try:
            mount = _pose2d(
                self._transforms.lookup(frames.BASE_LINK, frame, scan.stamp_ns)
            )
        except TransformError:
            mount = self._laser_mount
        base = Pose2D(x=robot.x, y=robot.y, yaw=robot.yaw)
        return _pose2d(_transform(base) @ _transform(mount))

    def _scan_points(self, robot: PoseView | None) -> list[float] | None:
        scan = self._fresh(self._keys.scan.expr)
        if not isinstance(scan, LaserScan) or robot is None:
            return None
        points = project_scan(
            scan.ranges_m,
            scan.angles_rad,
            scan.range_min,
            scan.range_max,
            self._laser_pose(scan, robot),
            self._config.scan_max_points,
        )
        return flat_points(points, 2)

    def frame(self, now_ns: int) -> str:
        """The live frame as JSON text for the page."""
        k, cfg = self._keys, self._config
        robot = self.robot(now_ns)
        held_amcl = self._held.get(k.amcl_pose.expr)
        amcl = held_amcl.message if held_amcl else None
        is_converged = None
        if isinstance(amcl, PoseWithCovarianceStamped):
            is_converged = converged(
                pose_view(amcl, "amcl"),
                cfg.converged_std_xy_m,
                cfg.converged_std_yaw_rad,
            )
        held_nav = self._held.get(k.nav_status.expr)
        nav = held_nav.message if held_nav else None
        base = self._fresh(k.base_state.expr)
        live = LiveFrame(
            robot=robot,
            scan=self._scan_points(robot),
            scan_frame=robot.frame if robot else "",
            particles=self._cached.get(k.amcl_particles.expr),
            plan=self._cached.get(k.plan.expr),
            local_plan=self._cached.get(k.local_plan.expr)
            if self._fresh(k.local_plan.expr)
            else None,
            nav=nav_view(nav) if isinstance(nav, NavStatus) else None,
            base=base_view(base) if isinstance(base, WheelState) else None,
            converged=is_converged,
            alive=self.alive,
            goal=self.goal,
            teleop=self.teleop,
        )
        return msgspec.json.encode(live).decode()
