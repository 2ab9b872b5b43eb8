"""Synthetic lidar returns for the scan-odometry tests: rays cast at wall segments."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from services.fusion.core.scan_odometry import Sweep

Segment = tuple[float, float, float, float]

# A 5 × 3 m room with a box in it: walls in every direction, corners to
# tell a shift along a wall from none.
ROOM: list[Segment] = [
    (0.0, 0.0, 5.0, 0.0),
    (5.0, 0.0, 5.0, 3.0),
    (5.0, 3.0, 0.0, 3.0),
    (0.0, 3.0, 0.0, 0.0),
    (2.0, 1.0, 2.6, 1.0),
    (2.6, 1.0, 2.6, 1.7),
    (2.6, 1.7, 2.0, 1.7),
    (2.0, 1.7, 2.0, 1.0),
]

# Two parallel walls 1.6 m apart, 200 m long: nothing fixes x.
CORRIDOR: list[Segment] = [
    (-100.0, 0.0, 100.0, 0.0),
    (-100.0, 1.6, 100.0, 1.6),
]


def cast(walls: list[Segment], x: float, y: float, yaw: float, angle: float) -> float:
    """Range from (x, y) along world angle ``yaw + angle`` to the nearest wall."""
    d = np.array([np.cos(yaw + angle), np.sin(yaw + angle)])
    best = np.inf
    for ax, ay, bx, by in walls:
        e = np.array([bx - ax, by - ay])
        o = np.array([ax - x, ay - y])
        det = -d[0] * e[1] + d[1] * e[0]
        if abs(det) < 1e-12:
            continue
        t = (-o[0] * e[1] + o[1] * e[0]) / det
        u = (d[0] * o[1] - d[1] * o[0]) / det
        if t > 0.0 and 0.0 <= u <= 1.0:
            best = min(best, t)
    return best


def ranges_from(
    walls: list[Segment],
    pose_at: Callable[[int], tuple[float, float, float]],
    beams: int,
) -> np.ndarray:
    """Beam k (angle k · 2π / beams) cast from ``pose_at(k)`` of a laser."""
    angles = np.arange(beams) * 2.0 * np.pi / beams
    return np.array([cast(walls, *pose_at(k), a) for k, a in enumerate(angles)])


def sweep(
    walls: list[Segment],
    pose: tuple[float, float, float],
    stamp_ns: int,
    *,
    beams: int = 360,
    period_s: float = 0.0,
) -> Sweep:
    """The returns of a still base at ``pose`` (laser at its origin, unturned)."""
    ranges = ranges_from(walls, lambda k: pose, beams)
    angles = np.arange(beams) * 2.0 * np.pi / beams
    hit = np.isfinite(ranges)
    points = np.column_stack(
        [ranges[hit] * np.cos(angles[hit]), ranges[hit] * np.sin(angles[hit])]
    )
    return Sweep(stamp_ns=stamp_ns, points=points, period_s=period_s)
