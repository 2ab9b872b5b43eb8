"""Where the robot is: the planner's frames, odometry and scans as it reads them.

One place for every lookup the planner makes: the robot in the global frame
at a scan's or the clock's time (composing the localizer's newest map → odom
when it is older than the tolerance), the robot in the odometry frame (what
the collision monitor carries its points by), the base's velocity, the laser
on the robot, and a scan de-skewed once for the costmaps and the monitor.
"""

from __future__ import annotations

import logging

from mecanav.config import MecanavConfig
from mecanav.deskew import ScanIntake
from mecanav.runtime import ExtrapolationError, Node, TransformError
from mecanav.runtime.tf import to_transform
from mecanav.se2 import Pose2, Twist2
from schemas import LaserScan
from services.planner import wire
from services.planner.core import Scan

log = logging.getLogger("services.planner.node")


class Lookup:
    """The planner's view of the robot's frames, odometry and scans."""

    def __init__(self, config: MecanavConfig, node: Node) -> None:
        self.cfg = config.planner
        self.laser = config.robot.laser
        self.tf = node.transforms(tolerance_s=self.cfg.transform_tolerance_s)
        self.intake = ScanIntake(
            self.laser,
            self.cfg.deskew,
            "middle",
            self.cfg.odom_frame,
            self.cfg.robot_base_frame,
        )
        # The localizer may publish map -> odom only now and then.
        self.map_to_odom = node.latest(
            node.keys.tf(self.cfg.global_frame, self.cfg.odom_frame)
        )
        # Only the newest odometry matters (its twist): a holder, not the
        # inbox, where 50 Hz odometry would crowd out scans and calls.
        self.odom = node.latest(node.keys.odom)
        self._observed: tuple[int, Scan] | None = None

    @property
    def velocity(self) -> Twist2:
        """The base's body velocity from the newest odometry (zero before any)."""
        odom = self.odom.value
        if odom is None:
            return Twist2()
        twist = odom.twist.twist
        return Twist2(twist.linear.x, twist.linear.y, twist.angular.z)

    def pose(self, stamp_ns: int) -> Pose2 | None:
        """The robot in the global frame at ``stamp_ns``, or None (logged).

        When the localizer's map -> odom is older than the lookup tolerance, its
        newest value is composed with odom -> base_link at ``stamp_ns``.
        """
        cfg = self.cfg
        try:
            t = self.tf.lookup(cfg.global_frame, cfg.robot_base_frame, stamp_ns)
        except ExtrapolationError as err:
            latest = self.map_to_odom.value
            if latest is None:
                log.debug("no robot pose: %s", err)
                return None
            try:
                odom_base = self.tf.lookup(
                    cfg.odom_frame, cfg.robot_base_frame, stamp_ns
                )
            except TransformError as err2:
                log.debug("no robot pose: %s", err2)
                return None
            t = to_transform(latest) @ odom_base
        except TransformError as err:
            log.debug("no robot pose: %s", err)
            return None
        return t.pose2()

    def odom_pose(self, stamp_ns: int | None = None) -> Pose2 | None:
        """The robot in the odometry frame at ``stamp_ns`` (default: the newest
        odometry), or None: what the collision monitor carries its points by."""
        if stamp_ns is None:
            odom = self.odom.value
            if odom is None:
                return None
            p = odom.pose.pose.to_2d()
            return Pose2(p.x, p.y, p.yaw)
        try:
            t = self.tf.lookup(self.cfg.odom_frame, self.cfg.robot_base_frame, stamp_ns)
        except TransformError:
            return None
        return t.pose2()

    @property
    def laser_on_robot(self) -> Pose2:
        """The laser in ``base_link``, from the shared robot description."""
        return Pose2(self.laser.x, self.laser.y, self.laser.yaw)

    def laser_pose(self, robot: Pose2) -> Pose2:
        """The laser in the global frame of a robot at ``robot``."""
        return robot.compose(self.laser_on_robot)

    def observation(self, scan: LaserScan) -> Scan:
        """``scan`` as the costmaps and the collision monitor take it, de-skewed
        to mid-revolution once (both read the same scan, one from the inbox
        and one from the newest-scan holder)."""
        if self._observed is None or self._observed[0] != scan.stamp_ns:
            beams = self.intake.beams(self.tf, scan)
            self._observed = (scan.stamp_ns, wire.scan(scan, beams))
        return self._observed[1]
