"""What a command or request must be before anything acts on it.

Decoding already refuses the wrong shape (a missing field, a string for a
number, arrays that do not fit). These checks refuse the right shape with
values no robot can act on: a number that is not finite, a position
farther than any map, a speed beyond any robot's, a quaternion that is no
rotation, an oversize string.
The node runtime applies them to every service request and to every
sample of a ``CHECKED`` type before a handler sees it: the commands, and
the sensor and estimate messages whose numbers are all meant to be finite
(a scan's ranges may hold NaN or inf for "no return": they are bytes, not
checked here; an ``Imu`` marks what it lacks with NaN: not checked).
"""

from __future__ import annotations

import math

import msgspec

from schemas.geometry import (
    Pose2D,
    PoseStamped,
    PoseWithCovarianceStamped,
    Quaternion,
    TransformStamped,
    TwistStamped,
    Vector3,
)
from schemas.navigation import OccupancyGrid, Odometry
from schemas.sensors import LaserScan
from schemas.status import SpawnObstacle

MAX_TEXT = 4096  # characters in any string field (a path, a frame, an id)
MAX_COORDINATE_M = 1.0e6  # a position beyond 1000 km is no place on a map
MAX_ITEMS = 4096  # entries of a tuple of numbers (a covariance has 36)
MAX_SPEED = 100.0  # m/s or rad/s: any command beyond is a fault, not a wish

# Samples of these types make a service act (drive, plan, relocalize, put
# an obstacle into the simulated world), or are what it acts on.
CHECKED: tuple[type, ...] = (
    TwistStamped,
    PoseStamped,
    PoseWithCovarianceStamped,
    SpawnObstacle,
    LaserScan,
    TransformStamped,
    OccupancyGrid,
    Odometry,
)
COVARIANCE_SIZES = (0, 36)  # unknown, or row-major 6 x 6


# Fields whose meaning bounds them more tightly than "finite": beyond these a
# scan's timing or geometry overflows what services compute from it.
_FIELD_BOUNDS: dict[type, dict[str, tuple[float, float]]] = {
    LaserScan: {
        "angle_min": (-2 * math.tau, 2 * math.tau),
        "angle_max": (-2 * math.tau, 2 * math.tau),
        "angle_increment": (-math.tau, math.tau),
        "time_increment": (-1.0, 1.0),
        "scan_time": (0.0, 60.0),
        "range_min": (0.0, 1.0e4),
        "range_max": (0.0, 1.0e4),
    },
    OccupancyGrid: {"resolution_m": (1e-3, 100.0)},
}


def problem(message: msgspec.Struct) -> str | None:
    """Why ``message`` must be refused, naming the field; None if it is fine."""
    found = _struct(message, "")
    if found is not None:
        return found
    for name, (lo, hi) in _FIELD_BOUNDS.get(type(message), {}).items():
        value = getattr(message, name)
        if not lo <= value <= hi:
            return f"{name}: expected {lo:g} to {hi:g}, got {value}"
    return None


def _struct(value: msgspec.Struct, path: str) -> str | None:
    if isinstance(value, Quaternion):
        return _quaternion(value, path)
    for name in value.__struct_fields__:
        found = _value(getattr(value, name), f"{path}{name}")
        if found is not None:
            return found
    if isinstance(value, Pose2D):  # a grid's origin, a planar pose
        for name in ("x", "y"):
            v = getattr(value, name)
            if abs(v) > MAX_COORDINATE_M:
                return f"{path}{name}: expected within ±{MAX_COORDINATE_M:g} m, got {v}"
    if isinstance(value, Vector3):
        bound = _BOUNDS.get(path.rsplit(".", 2)[-2] if "." in path else "")
        if bound is not None:
            limit, unit = bound
            for name in ("x", "y", "z"):
                v = getattr(value, name)
                if abs(v) > limit:
                    return f"{path}{name}: expected within ±{limit:g} {unit}, got {v}"
    return None


# The bound of a Vector3 by the field it is in.
_BOUNDS = {
    "position": (MAX_COORDINATE_M, "m"),
    "linear": (MAX_SPEED, "m/s"),
    "angular": (MAX_SPEED, "rad/s"),
}


def _value(value: object, path: str) -> str | None:
    if isinstance(value, float):
        if not math.isfinite(value):
            return f"{path}: expected a finite number, got {value}"
    elif isinstance(value, str):
        if len(value) > MAX_TEXT:
            return f"{path}: expected at most {MAX_TEXT} characters, got {len(value)}"
    elif isinstance(value, msgspec.Struct):
        return _struct(value, f"{path}.")
    elif isinstance(value, tuple | list):
        if len(value) > MAX_ITEMS:
            return f"{path}: expected at most {MAX_ITEMS} entries, got {len(value)}"
        if path.endswith("covariance") and len(value) not in COVARIANCE_SIZES:
            return f"{path}: expected 0 or 36 entries (6 x 6), got {len(value)}"
        for i, item in enumerate(value):
            found = _value(item, f"{path}[{i}]")
            if found is not None:
                return found
    return None


def _quaternion(q: Quaternion, path: str) -> str | None:
    # Any other norm is a rotation once normalised (``Quaternion.yaw`` does
    # not assume unit length); beyond these its squares are no numbers.
    norm = math.hypot(q.x, q.y, q.z, q.w)
    if not 1e-6 <= norm <= 1e6:
        return (
            f"{path.rstrip('.')}: expected a rotation (a quaternion of norm "
            f"1e-6 to 1e6), got ({q.x}, {q.y}, {q.z}, {q.w})"
        )
    return None
