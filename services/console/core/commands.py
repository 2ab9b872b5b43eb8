"""What the page asks for (JSON text frames), and the messages that carry it out."""

from __future__ import annotations

from typing import Annotated, Union

import msgspec
from msgspec import Meta

from mecanav.robot import Limits
from schemas import (
    NavigateToPoseRequest,
    Pose,
    PoseStamped,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
    Twist,
    Vector3,
)
from services.console.core.errors import BadCommand

Unit = Annotated[float, Meta(ge=-1.0, le=1.0)]


class _Command(msgspec.Struct, frozen=True, kw_only=True, tag_field="op"):
    pass


class SetPose(_Command, frozen=True, kw_only=True, tag="set_pose"):
    """2D Pose Estimate: the robot is at (x, y) facing yaw, map frame."""

    x: float
    y: float
    yaw: float


class Goal(_Command, frozen=True, kw_only=True, tag="goal"):
    """2D Nav Goal: drive to (x, y) and face yaw, map frame."""

    x: float
    y: float
    yaw: float


class Cancel(_Command, frozen=True, kw_only=True, tag="cancel"):
    goal_id: str = ""


class Teleop(_Command, frozen=True, kw_only=True, tag="teleop"):
    """Stick deflections in [-1, 1]: forward, left (strafe), counter-clockwise."""

    vx: Unit = 0.0
    vy: Unit = 0.0
    wz: Unit = 0.0


class Stop(_Command, frozen=True, kw_only=True, tag="stop"):
    """Teleop released: stop the robot now."""


class SaveMap(_Command, frozen=True, kw_only=True, tag="save_map"):
    path: str = ""


Command = Union[SetPose, Goal, Cancel, Teleop, Stop, SaveMap]  # noqa: UP007
_decoder = msgspec.json.Decoder(Command)


def parse_command(text: str | bytes) -> Command:
    """The command a page sent; ``BadCommand`` saying why when it is none."""
    try:
        return _decoder.decode(text)
    except (msgspec.DecodeError, msgspec.ValidationError) as err:
        raise BadCommand(
            "expected a JSON command with op set_pose, goal, cancel, teleop, stop "
            f"or save_map, got {str(text)[:80]!r}: {err}"
        ) from err


def pose_estimate(
    command: SetPose, stamp_ns: int, std_xy_m: float, std_yaw_rad: float
) -> PoseWithCovarianceStamped:
    """The ``initialpose`` message of a pose estimate, as rviz sends it: x and y
    variances ``std_xy_m²``, yaw variance ``std_yaw_rad²``, the rest zero.
    """
    covariance = [0.0] * 36
    covariance[0] = covariance[7] = std_xy_m**2
    covariance[35] = std_yaw_rad**2
    return PoseWithCovarianceStamped(
        stamp_ns=stamp_ns,
        frame_id="map",
        pose=PoseWithCovariance(
            pose=Pose.planar(command.x, command.y, command.yaw),
            covariance=tuple(covariance),
        ),
    )


def navigate_request(command: Goal, stamp_ns: int) -> NavigateToPoseRequest:
    return NavigateToPoseRequest(
        goal=PoseStamped(
            stamp_ns=stamp_ns,
            frame_id="map",
            pose=Pose.planar(command.x, command.y, command.yaw),
        )
    )


def teleop_twist(
    command: Teleop, linear_mps: float, angular_radps: float, limits: Limits
) -> Twist:
    """The body twist for stick deflections, scaled and clamped to the limits."""

    def clamp(value: float, limit: float) -> float:
        return max(-limit, min(limit, value))

    return Twist(
        linear=Vector3(
            x=clamp(command.vx * linear_mps, limits.max_vel_x),
            y=clamp(command.vy * linear_mps, limits.max_vel_y),
        ),
        angular=Vector3(z=clamp(command.wz * angular_radps, limits.max_vel_theta)),
    )
