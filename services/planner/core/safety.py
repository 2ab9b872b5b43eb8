"""The collision monitor: slows, then stops, the base on the raw scan alone.

Independent of the costmaps (Nav2's collision_monitor idea): scan points in
``base_link`` are checked against the footprint grown by a stop margin and a
slowdown margin. The stop check looks ahead: the command is held for a short
horizon and the robot stops if that would bring a point inside the stop zone
closer than it is now, so the base can always move away from what is near.
Given the robot's odometry pose when the scan was taken and now, the points
are carried along with the robot's motion since: a scan is up to a lidar
revolution plus its delivery old, 10 cm of travel at full speed, more than
the stop margin.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from mecanav.se2 import Pose2, Twist2

from .footprint import Footprint
from .obstacle import Scan


class SafetyAction(enum.Enum):
    CLEAR = "clear"
    SLOWDOWN = "slowdown"
    STOP = "stop"


@dataclass(frozen=True, slots=True)
class Verdict:
    """The command after the monitor, and what it did."""

    command: Twist2
    action: SafetyAction


class CollisionMonitor:
    """Limits commands against the latest scan's points.

    Parameters
    ----------
    cfg : a ``SafetyConfig`` (stop_margin_m, slowdown_margin_m, slowdown_ratio,
        horizon_s, horizon_steps).
    footprint : the robot's footprint.
    """

    def __init__(self, cfg, footprint: Footprint) -> None:
        self.cfg = cfg
        self._half = np.array([0.5 * footprint.length_m, 0.5 * footprint.width_m])
        self._points = np.zeros((0, 2))
        self._seen_from: Pose2 | None = None
        self._times = np.linspace(
            cfg.horizon_s / cfg.horizon_steps, cfg.horizon_s, cfg.horizon_steps
        )

    def update(
        self, scan: Scan, laser_in_base: Pose2, odom_pose: Pose2 | None = None
    ) -> None:
        """Keep the scan's valid returns as points (n, 2) in ``base_link``;
        ``odom_pose``: where the robot was (odometry frame) when it took them."""
        self._seen_from = odom_pose
        r = np.asarray(scan.ranges_m, dtype=np.float64)
        ok = np.isfinite(r) & (r >= scan.range_min_m) & (r <= scan.range_max_m)
        a = np.asarray(scan.angles_rad, dtype=np.float64)[ok] + laser_in_base.yaw
        self._points = np.column_stack(
            (laser_in_base.x + r[ok] * np.cos(a), laser_in_base.y + r[ok] * np.sin(a))
        )

    def clear(self) -> None:
        self._points = np.zeros((0, 2))
        self._seen_from = None

    def _points_now(self, odom_pose: Pose2 | None) -> np.ndarray:
        """The points in ``base_link`` at ``odom_pose`` (as seen, without one)."""
        then = self._seen_from
        if odom_pose is None or then is None:
            return self._points
        # p_now = R(now)ᵀ (t_then − t_now + R(then) p_then)
        c0, s0 = np.cos(then.yaw), np.sin(then.yaw)
        wx = then.x + c0 * self._points[:, 0] - s0 * self._points[:, 1]
        wy = then.y + s0 * self._points[:, 0] + c0 * self._points[:, 1]
        c1, s1 = np.cos(odom_pose.yaw), np.sin(odom_pose.yaw)
        dx, dy = wx - odom_pose.x, wy - odom_pose.y
        return np.column_stack((c1 * dx + s1 * dy, -s1 * dx + c1 * dy))

    def _gap(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (m, Chebyshev) from the footprint's edge, < 0 inside."""
        return (np.abs(points) - self._half).max(axis=-1)

    def check(self, command: Twist2, odom_pose: Pose2 | None = None) -> Verdict:
        """``command`` kept, scaled down, or replaced by a stop; ``odom_pose``:
        where the robot is now, in the frame of ``update``'s."""
        cfg = self.cfg
        if len(self._points) == 0:
            return Verdict(command=command, action=SafetyAction.CLEAR)
        points = self._points_now(odom_pose)
        now = self._gap(points)
        ahead = self._gap(self._future(command, points))
        closer = ahead < now[None, :] - 1e-9
        if ((ahead < cfg.stop_margin_m) & closer).any():
            return Verdict(command=Twist2(), action=SafetyAction.STOP)
        if ((ahead < cfg.slowdown_margin_m) & closer).any():
            k = cfg.slowdown_ratio
            slowed = Twist2(k * command.vx, k * command.vy, k * command.wz)
            return Verdict(command=slowed, action=SafetyAction.SLOWDOWN)
        return Verdict(command=command, action=SafetyAction.CLEAR)

    def _future(self, command: Twist2, points: np.ndarray) -> np.ndarray:
        """The points (T, n, 2) seen from the robot after each horizon time."""
        t = self._times
        w = command.wz
        if abs(w) < 1e-9:
            dx, dy, th = command.vx * t, command.vy * t, 0.0 * t
        else:
            s, c = np.sin(w * t) / w, (1.0 - np.cos(w * t)) / w
            dx = s * command.vx - c * command.vy
            dy = c * command.vx + s * command.vy
            th = w * t
        rel = points[None, :, :] - np.stack((dx, dy), axis=-1)[:, None, :]
        cos_t, sin_t = np.cos(th)[:, None], np.sin(th)[:, None]
        x = cos_t * rel[..., 0] + sin_t * rel[..., 1]
        y = -sin_t * rel[..., 0] + cos_t * rel[..., 1]
        return np.stack((x, y), axis=-1)
