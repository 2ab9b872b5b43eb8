"""Scan preprocessing: ranges and angles to endpoints in ``base_link``."""

from __future__ import annotations

import math

import numpy as np

from services.slam.config import LaserMount
from services.slam.core.errors import ScanError


def endpoints(
    ranges_m: np.ndarray,
    angles_rad: np.ndarray,
    min_range_m: float,
    max_range_m: float,
    mount: LaserMount,
) -> np.ndarray:
    """(N, 2) endpoints in ``base_link`` of the beams with a usable return.

    Beams that are not finite or fall outside ``[min_range_m, max_range_m]``
    are dropped (hector's ``laser_min_dist`` / ``laser_max_dist``). Works for
    any beam count and field of view.
    """
    ranges = np.asarray(ranges_m, dtype=np.float64)
    angles = np.asarray(angles_rad, dtype=np.float64)
    if ranges.ndim != 1 or ranges.shape != angles.shape:
        raise ScanError(
            "expected 1-D ranges_m and angles_rad of equal length, got shapes "
            f"{ranges.shape} and {angles.shape} in endpoints()"
        )
    ok = np.isfinite(ranges) & (ranges >= min_range_m) & (ranges <= max_range_m)
    r = ranges[ok]
    a = angles[ok] + mount.yaw_rad
    return np.column_stack([mount.x_m + r * np.cos(a), mount.y_m + r * np.sin(a)])


def subsample(points: np.ndarray, max_points: int) -> np.ndarray:
    """At most ``max_points`` points, evenly strided (the input is not changed)."""
    if len(points) <= max_points:
        return points
    stride = math.ceil(len(points) / max_points)
    return points[::stride]


def within(points: np.ndarray, origin_xy: np.ndarray, max_range_m: float) -> np.ndarray:
    """The points closer than ``max_range_m`` to ``origin_xy``."""
    d = np.hypot(points[:, 0] - origin_xy[0], points[:, 1] - origin_xy[1])
    return points[d <= max_range_m]
