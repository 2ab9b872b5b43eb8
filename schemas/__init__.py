"""mecanav message contracts: msgspec Structs and the key expressions they travel on.

The public surface is what this module exports. Evolution rules are in
``schemas.message``; the keys in ``schemas.keys``.
"""

from __future__ import annotations

from typing import Any, Union

import msgspec

from schemas.base import LinkState, LinkStats, WheelState
from schemas.geometry import (
    Pose,
    Pose2D,
    PoseStamped,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
    Quaternion,
    TransformStamped,
    Twist,
    TwistStamped,
    TwistWithCovariance,
    TwistWithCovarianceStamped,
    Vector3,
)
from schemas.keys import KeyNameError, Keys, Service, Topic
from schemas.message import Message, Stamped
from schemas.navigation import (
    Hypothesis,
    Localization,
    NavResult,
    NavState,
    NavStatus,
    OccupancyGrid,
    OccupancyGridUpdate,
    Odometry,
    ParticleCloud,
    Path,
    PoseArray,
)
from schemas.requests import (
    CancelRequest,
    CancelResponse,
    GlobalLocalizationRequest,
    GlobalLocalizationResponse,
    NavigateToPoseRequest,
    NavigateToPoseResponse,
    ResetOdometryRequest,
    ResetOdometryResponse,
    ResetSlamRequest,
    ResetSlamResponse,
    Response,
    ResumeSlamRequest,
    ResumeSlamResponse,
    SaveMapRequest,
    SaveMapResponse,
    SerializeSlamRequest,
    SerializeSlamResponse,
    SetPoseRequest,
    SetPoseResponse,
)
from schemas.sensors import Imu, LaserScan
from schemas.status import Clock, Collision, Diagnostics, SpawnObstacle


def _concrete(cls: type[Message]) -> list[type[Message]]:
    found = []
    for sub in cls.__subclasses__():
        found.append(sub)
        found.extend(_concrete(sub))
    return found


MESSAGE_TYPES: tuple[type[Message], ...] = tuple(
    sorted(
        {t for t in _concrete(Message) if t not in (Stamped, Response)},
        key=lambda t: t.__name__,
    )
)
"""Every message type, sorted by name: what ``mecanav schemas`` documents."""

# A union built at run time: to a type checker it is no type, only a value.
AnyMessage: Any = Union[MESSAGE_TYPES]  # noqa: UP007 - a runtime union of classes
"""Decodes any mecanav message by its ``type`` tag (``mecanav echo``)."""


def json_schema() -> dict:
    """One JSON Schema (draft 2020-12) that any mecanav message, as JSON,
    validates against: each type's definition under ``$defs``, every
    ``$ref`` into it (what ``mecanav schemas`` prints)."""
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "mecanav messages",
        **msgspec.json.schema(AnyMessage),
    }


__all__ = [
    "AnyMessage",
    "CancelRequest",
    "CancelResponse",
    "Clock",
    "Collision",
    "Diagnostics",
    "GlobalLocalizationRequest",
    "GlobalLocalizationResponse",
    "Imu",
    "KeyNameError",
    "Keys",
    "LaserScan",
    "LinkState",
    "LinkStats",
    "MESSAGE_TYPES",
    "Message",
    "NavResult",
    "NavState",
    "NavStatus",
    "NavigateToPoseRequest",
    "NavigateToPoseResponse",
    "OccupancyGrid",
    "OccupancyGridUpdate",
    "Odometry",
    "Hypothesis",
    "Localization",
    "ParticleCloud",
    "Path",
    "Pose",
    "Pose2D",
    "PoseArray",
    "PoseStamped",
    "PoseWithCovariance",
    "PoseWithCovarianceStamped",
    "Quaternion",
    "ResetOdometryRequest",
    "ResetOdometryResponse",
    "Response",
    "ResetSlamRequest",
    "ResetSlamResponse",
    "ResumeSlamRequest",
    "ResumeSlamResponse",
    "SaveMapRequest",
    "SaveMapResponse",
    "SerializeSlamRequest",
    "SerializeSlamResponse",
    "Service",
    "SetPoseRequest",
    "SetPoseResponse",
    "SpawnObstacle",
    "Stamped",
    "Topic",
    "TransformStamped",
    "Twist",
    "TwistStamped",
    "TwistWithCovariance",
    "TwistWithCovarianceStamped",
    "Vector3",
    "WheelState",
    "json_schema",
]
