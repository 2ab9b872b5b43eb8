"""A laser scan's returns as points in the map frame, thinned for display."""

from __future__ import annotations

import math

import numpy as np

from schemas import Pose2D


def project_scan(
    ranges_m: np.ndarray,
    angles_rad: np.ndarray,
    range_min_m: float,
    range_max_m: float,
    laser_pose: Pose2D,
    max_points: int,
) -> np.ndarray:
    """Returns of a planar scan as ``(n, 2)`` points (x, y) in the frame the
    laser's pose is given in.

    Beams without a return (``inf``, NaN) or outside ``[range_min_m,
    range_max_m]`` are left out (a ``range_max_m`` of 0 means no upper bound).
    Every k-th remaining return is kept so that at most ``max_points`` stay.

    p = R(yaw) · (r cos θ, r sin θ) + (x, y)
    """
    r = np.asarray(ranges_m, dtype=float)
    a = np.asarray(angles_rad, dtype=float)
    if r.shape != a.shape:
        raise ValueError(
            f"expected one angle per range, got {a.shape} angles for {r.shape} ranges"
        )
    keep = np.isfinite(r) & (r >= range_min_m)
    if range_max_m > 0:
        keep &= r <= range_max_m
    r, a = r[keep], a[keep]
    stride = max(1, math.ceil(len(r) / max_points))
    r, a = r[::stride], a[::stride]
    heading = a + laser_pose.yaw
    return np.column_stack(
        (laser_pose.x + r * np.cos(heading), laser_pose.y + r * np.sin(heading))
    )
