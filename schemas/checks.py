"""What a command or request must be before anything acts on it.

Decoding already refuses the wrong shape (a missing field, a string for a
number, arrays that do not fit). These checks refuse the right shape with
values no robot can act on: a number that is not finite, a position
farther than any map, a quaternion that is no rotation, an oversize string.
The node runtime applies them to every service request and to every
sample of an acting type (``ACTING``) before a handler sees it.
"""

from __future__ import annotations

import math

import msgspec

from schemas.geometry import (
    PoseStamped,
    PoseWithCovarianceStamped,
    Quaternion,
    TwistStamped,
    Vector3,
)

MAX_TEXT = 4096  # characters in any string field (a path, a frame, an id)
MAX_COORDINATE_M = 1.0e6  # a position beyond 1000 km is no place on a map
MAX_ITEMS = 4096  # entries of a tuple of numbers (a covariance has 36)

# Samples of these types make a service act (drive, plan, relocalize).
ACTING: tuple[type, ...] = (TwistStamped, PoseStamped, PoseWithCovarianceStamped)


def problem(message: msgspec.Struct) -> str | None:
    """Why ``message`` must be refused, naming the field; None if it is fine."""
    return _struct(message, "")


def _struct(value: msgspec.Struct, path: str) -> str | None:
    if isinstance(value, Quaternion):
        return _quaternion(value, path)
    for name in value.__struct_fields__:
        found = _value(getattr(value, name), f"{path}{name}")
        if found is not None:
            return found
    if isinstance(value, Vector3) and path.endswith("position."):
        for name in ("x", "y", "z"):
            v = getattr(value, name)
            if abs(v) > MAX_COORDINATE_M:
                return f"{path}{name}: expected within ±{MAX_COORDINATE_M:g} m, got {v}"
    return None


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
