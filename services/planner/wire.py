"""Conversions between the planner core's types and the wire's messages."""

from __future__ import annotations

import numpy as np

import schemas
from mecanav.deskew import Beams
from mecanav.se2 import Pose2, Twist2
from schemas import (
    LaserScan,
    NavResult,
    NavStatus,
    OccupancyGrid,
    Path,
    Pose,
    Pose2D,
    TwistStamped,
)
from schemas.geometry import Twist, Vector3
from services.planner.core import (
    Costmap,
    GridGeometry,
    InvalidInput,
    NavProgress,
    NavState,
    Plan,
    Scan,
    downsample,
    to_occupancy,
)

# Navigator states as the wire's NavStatus names them: a recovering navigation
# is "following" with ``recovering`` set (the state's values are fixed).
WIRE_STATE: dict[NavState, schemas.NavState] = {
    NavState.IDLE: "idle",
    NavState.FOLLOWING: "following",
    NavState.ROTATING: "rotating",
    NavState.RECOVERING: "following",
    NavState.SUCCEEDED: "succeeded",
    NavState.FAILED: "failed",
    NavState.CANCELLED: "cancelled",
}


def grid_geometry(grid: OccupancyGrid) -> GridGeometry:
    """Where a map's cells sit; maps must not be rotated."""
    if abs(grid.origin.yaw) > 1e-6:
        raise InvalidInput(f"map origin yaw must be 0, got {grid.origin.yaw:.4f} rad")
    return GridGeometry(
        resolution_m=grid.resolution_m,
        origin_x_m=grid.origin.x,
        origin_y_m=grid.origin.y,
        rows=grid.height,
        cols=grid.width,
    )


def scan(message: LaserScan, beams: Beams) -> Scan:
    return Scan(
        ranges_m=beams.ranges_m.astype(np.float64),
        angles_rad=beams.angles_rad,
        range_min_m=message.range_min,
        range_max_m=message.range_max,
    )


def twist(velocity: Twist2, stamp_ns: int, frame_id: str) -> TwistStamped:
    return TwistStamped(
        stamp_ns=stamp_ns,
        frame_id=frame_id,
        twist=Twist(
            linear=Vector3(x=velocity.vx, y=velocity.vy),
            angular=Vector3(z=velocity.wz),
        ),
    )


def path(plan: Plan, stamp_ns: int, frame_id: str) -> Path:
    return Path.from_array(plan.poses, stamp_ns=stamp_ns, frame_id=frame_id)


def costmap_grid(
    costmap: Costmap, factor: int, stamp_ns: int, frame_id: str
) -> OccupancyGrid:
    """A downsampled display copy, costs translated as costmap_2d publishes them."""
    small = downsample(costmap, factor)
    geo = small.geometry
    return OccupancyGrid.from_array(
        to_occupancy(small.cost),
        stamp_ns=stamp_ns,
        frame_id=frame_id,
        resolution_m=geo.resolution_m,
        origin=Pose2D(x=geo.origin_x_m, y=geo.origin_y_m),
    )


def nav_status(
    status: NavProgress, goal: Pose2 | None, goal_id: str, stamp_ns: int, frame_id: str
) -> NavStatus:
    goal = goal or Pose2(0.0, 0.0)
    message = status.reason
    if status.state is NavState.RECOVERING:
        message = f"recovering ({status.recoveries}) after {status.reason}"
    return NavStatus(
        stamp_ns=stamp_ns,
        frame_id=frame_id,
        goal_id=goal_id,
        state=WIRE_STATE[status.state],
        goal=Pose.planar(goal.x, goal.y, goal.yaw),
        distance_remaining_m=status.distance_remaining_m,
        error_code=status.error_code if status.state is NavState.FAILED else "",
        message=message,
        recoveries=status.recoveries,
        recovering=status.state is NavState.RECOVERING,
    )


def nav_result(
    status: NavProgress,
    goal_id: str,
    error_m: float,
    error_yaw_rad: float,
    stamp_ns: int,
    frame_id: str,
) -> NavResult:
    return NavResult(
        stamp_ns=stamp_ns,
        frame_id=frame_id,
        goal_id=goal_id,
        state=WIRE_STATE[status.state],
        error_code=status.error_code if status.state is NavState.FAILED else "",
        message=status.reason,
        final_error_m=error_m,
        final_yaw_error_rad=error_yaw_rad,
    )
