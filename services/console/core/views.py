"""Messages turned into what the page draws: small JSON-ready structs."""

from __future__ import annotations

import math

import msgspec
import numpy as np

from schemas import NavStatus, PoseWithCovarianceStamped, WheelState


class PoseView(msgspec.Struct, frozen=True, kw_only=True):
    """The robot's planar pose in the map (or odom) frame and its spread."""

    x: float
    y: float
    yaw: float
    frame: str = "map"
    source: str = ""
    std_xy_m: float | None = None
    std_yaw_rad: float | None = None


class NavView(msgspec.Struct, frozen=True, kw_only=True):
    state: str
    goal_id: str
    goal_x: float
    goal_y: float
    goal_yaw: float
    distance_remaining_m: float
    error_code: str
    message: str


class BaseView(msgspec.Struct, frozen=True, kw_only=True):
    link: str
    watchdog_tripped: bool
    imu_ok: bool
    reconnects: int
    crc_errors: int


class LiveFrame(msgspec.Struct, frozen=True, kw_only=True):
    """What the page redraws at display rate; absent parts are ``None``."""

    kind: str = "live"
    robot: PoseView | None = None
    scan: list[float] | None = None
    """Flat x0, y0, x1, y1 … in the frame of ``robot``."""
    scan_frame: str = ""
    particles: list[float] | None = None
    """Flat x0, y0, yaw0, x1 … in the map frame."""
    plan: list[float] | None = None
    local_plan: list[float] | None = None
    nav: NavView | None = None
    base: BaseView | None = None
    converged: bool | None = None
    alive: list[str] | None = None
    goal: PoseView | None = None
    teleop: bool = False


def pose_view(message: PoseWithCovarianceStamped, source: str) -> PoseView:
    """The planar pose of a pose estimate, with standard deviations from its
    covariance (row-major 6 × 6 over x, y, z, roll, pitch, yaw): the larger of
    the x and y deviations, and the yaw one. None where the covariance is unknown.
    """
    pose = message.pose.pose.to_2d()
    cov = message.pose.covariance
    std_xy = std_yaw = None
    if len(cov) == 36:
        std_xy = math.sqrt(max(cov[0], cov[7], 0.0))
        std_yaw = math.sqrt(max(cov[35], 0.0))
    return PoseView(
        x=pose.x,
        y=pose.y,
        yaw=pose.yaw,
        frame=message.frame_id or "map",
        source=source,
        std_xy_m=std_xy,
        std_yaw_rad=std_yaw,
    )


def converged(view: PoseView, std_xy_m: float, std_yaw_rad: float) -> bool | None:
    """Whether a localizer's spread is inside both thresholds (None: unknown)."""
    if view.std_xy_m is None or view.std_yaw_rad is None:
        return None
    return view.std_xy_m <= std_xy_m and view.std_yaw_rad <= std_yaw_rad


def flat_points(rows: np.ndarray, columns: int, decimals: int = 3) -> list[float]:
    """The first ``columns`` columns of ``rows`` as one flat, rounded list."""
    block = np.asarray(rows, dtype=float)[:, :columns]
    return np.round(block, decimals).ravel().tolist()


def nav_view(status: NavStatus) -> NavView:
    goal = status.goal.to_2d()
    return NavView(
        state=status.state,
        goal_id=status.goal_id,
        goal_x=goal.x,
        goal_y=goal.y,
        goal_yaw=goal.yaw,
        distance_remaining_m=status.distance_remaining_m,
        error_code=status.error_code,
        message=status.message,
    )


def base_view(state: WheelState) -> BaseView:
    return BaseView(
        link=state.link,
        watchdog_tripped=state.watchdog_tripped,
        imu_ok=state.imu_ok,
        reconnects=state.stats.reconnects,
        crc_errors=state.stats.crc_errors,
    )
