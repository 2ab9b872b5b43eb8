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
    found = _struct(message, ())
    if found is not None:
        return found
    for name, (lo, hi) in _FIELD_BOUNDS.get(type(message), {}).items():
        value = getattr(message, name)
        if not lo <= value <= hi:
            return f"{name}: expected {lo:g} to {hi:g}, got {value}"
    return None


# The bound of a Vector3 by the field it is in.
_BOUNDS = {
    "position": (MAX_COORDINATE_M, "m"),
    "linear": (MAX_SPEED, "m/s"),
    "angular": (MAX_SPEED, "rad/s"),
}


def _at(path: tuple[str, ...], name: str | None = None) -> str:
    """A field's name as the refusal says it (``pose.position.x``), built
    only when something is refused: the walk itself runs on every sample."""
    return ".".join((*path, name) if name is not None else path)


def _struct(value: msgspec.Struct, path: tuple[str, ...]) -> str | None:
    if type(value) is Quaternion:
        return _quaternion(value, path)
    for name in value.__struct_fields__:
        v = getattr(value, name)
        kind = type(v)
        if kind is float:
            if v - v != 0.0:  # NaN or ±inf
                return f"{_at(path, name)}: expected a finite number, got {v}"
        elif kind is str:
            if len(v) > MAX_TEXT:
                return (
                    f"{_at(path, name)}: expected at most {MAX_TEXT} characters, "
                    f"got {len(v)}"
                )
        elif kind is tuple or kind is list:
            found = _sequence(v, (*path, name))
            if found is not None:
                return found
        elif isinstance(v, msgspec.Struct):
            found = _struct(v, (*path, name))
            if found is not None:
                return found
    return _bounded(value, path)


def _sequence(value: tuple | list, path: tuple[str, ...]) -> str | None:
    if len(value) > MAX_ITEMS:
        return f"{_at(path)}: expected at most {MAX_ITEMS} entries, got {len(value)}"
    if path[-1].endswith("covariance") and len(value) not in COVARIANCE_SIZES:
        return f"{_at(path)}: expected 0 or 36 entries (6 x 6), got {len(value)}"
    for i, item in enumerate(value):
        if type(item) is float and item - item != 0.0:
            return f"{_at(path)}[{i}]: expected a finite number, got {item}"
    return None


def _bounded(value: msgspec.Struct, path: tuple[str, ...]) -> str | None:
    """A planar pose's or a vector's bound by what it is (a position, a
    speed); None within it."""
    names: tuple[str, ...]
    if type(value) is Pose2D:  # a grid's origin, a planar pose
        limit, unit, names = MAX_COORDINATE_M, "m", ("x", "y")
    elif type(value) is Vector3 and path and path[-1] in _BOUNDS:
        (limit, unit), names = _BOUNDS[path[-1]], ("x", "y", "z")
    else:
        return None
    for name in names:
        v = getattr(value, name)
        if abs(v) > limit:
            return f"{_at(path, name)}: expected within ±{limit:g} {unit}, got {v}"
    return None


def _quaternion(q: Quaternion, path: tuple[str, ...]) -> str | None:
    # Any other norm is a rotation once normalised (``Quaternion.yaw`` does
    # not assume unit length); beyond these its squares are no numbers.
    norm = math.hypot(q.x, q.y, q.z, q.w)
    if not 1e-6 <= norm <= 1e6:
        return (
            f"{_at(path)}: expected a rotation (a quaternion of norm "
            f"1e-6 to 1e6), got ({q.x}, {q.y}, {q.z}, {q.w})"
        )
    return None
