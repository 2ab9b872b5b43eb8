"""Request/response pairs of the services' queryables.

Every response carries ``ok``, an ``error_code`` naming the failure
(``StartOccupied``, ``NoMap``, …) and a readable ``error``; the client turns
a response with ``ok = False`` into a ``ServiceError``.
"""

from __future__ import annotations

from schemas.geometry import PoseStamped, PoseWithCovarianceStamped
from schemas.message import Message


class Response(Message, frozen=True, kw_only=True):
    ok: bool = True
    error_code: str = ""
    error: str = ""


class SetPoseRequest(Message, frozen=True, kw_only=True):
    """Set a localizer's (or odometry's) pose estimate."""

    pose: PoseWithCovarianceStamped = PoseWithCovarianceStamped()


class SetPoseResponse(Response, frozen=True, kw_only=True):
    pass


class SaveMapRequest(Message, frozen=True, kw_only=True):
    """Save the current map as map_server YAML + PGM at ``path`` (no suffix)."""

    path: str = "map"


class SaveMapResponse(Response, frozen=True, kw_only=True):
    yaml_path: str = ""
    image_path: str = ""


class ResetSlamRequest(Message, frozen=True, kw_only=True):
    """Drop SLAM's graph and map; the next scan starts a new map."""


class ResetSlamResponse(Response, frozen=True, kw_only=True):
    scans_dropped: int = 0


class SerializeSlamRequest(Message, frozen=True, kw_only=True):
    """Write the whole SLAM session (graph, submaps, odometry state) to ``path``."""

    path: str = "slam.session"


class SerializeSlamResponse(Response, frozen=True, kw_only=True):
    path: str = ""
    size_bytes: int = 0
    scans: int = 0
    keyframes: int = 0


class ResumeSlamRequest(Message, frozen=True, kw_only=True):
    """Replace SLAM's session with the one saved at ``path`` and map on from it.

    The robot is taken to stand where the session stopped and odometry counts
    from the next scan; ``keep_odometry`` instead trusts the saved odometry
    pose (the odometry kept running, in the same frame, since the save).
    """

    path: str = "slam.session"
    keep_odometry: bool = False


class ResumeSlamResponse(Response, frozen=True, kw_only=True):
    scans: int = 0
    keyframes: int = 0


class GlobalLocalizationRequest(Message, frozen=True, kw_only=True):
    """Forget the pose and search the whole map for the robot."""


class GlobalLocalizationResponse(Response, frozen=True, kw_only=True):
    particles: int = 0


class NavigateToPoseRequest(Message, frozen=True, kw_only=True):
    """Drive to ``goal``; tolerances of 0 mean the planner's configured ones."""

    goal: PoseStamped = PoseStamped()
    xy_tolerance_m: float = 0.0
    yaw_tolerance_rad: float = 0.0


class NavigateToPoseResponse(Response, frozen=True, kw_only=True):
    goal_id: str = ""


class CancelRequest(Message, frozen=True, kw_only=True):
    """Cancel a navigation goal (empty id: whatever goal is active)."""

    goal_id: str = ""


class CancelResponse(Response, frozen=True, kw_only=True):
    pass


class ResetOdometryRequest(Message, frozen=True, kw_only=True):
    """Put the odometry back at the origin (or at ``pose``)."""

    pose: PoseWithCovarianceStamped = PoseWithCovarianceStamped()


class ResetOdometryResponse(Response, frozen=True, kw_only=True):
    pass
