"""Paths as pose arrays: densifying, headings, and checking them against a costmap."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .costmap import INSCRIBED, NO_INFORMATION, Costmap


@dataclass(frozen=True, slots=True)
class Plan:
    """A global plan.

    poses : (n, 3) x, y, yaw in the costmap's frame, about one cell apart; the
        first is the start position, the last the goal pose.
    cost : the grid search's path cost, metres weighted by ``1 + w·cost/252``.
    length_m : length of the poses' polyline.
    """

    poses: np.ndarray
    cost: float
    length_m: float


def densify(points: np.ndarray, spacing_m: float) -> np.ndarray:
    """The polyline through ``points`` (n, 2) resampled at most ``spacing_m`` apart."""
    if len(points) < 2:
        return np.array(points, dtype=np.float64)
    seg = np.diff(points, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    out = [points[:1]]
    for a, d, length in zip(points[:-1], seg, seg_len, strict=True):
        n = max(1, int(np.ceil(length / spacing_m)))
        t = (np.arange(1, n + 1) / n)[:, None]
        out.append(a + t * d)
    return np.concatenate(out)


def with_headings(points: np.ndarray, goal_yaw: float) -> np.ndarray:
    """Poses (n, 3): each point faces the next one; the last takes ``goal_yaw``."""
    poses = np.zeros((len(points), 3))
    poses[:, :2] = points
    if len(points) > 1:
        d = np.diff(points, axis=0)
        poses[:-1, 2] = np.arctan2(d[:, 1], d[:, 0])
    poses[-1, 2] = goal_yaw
    return poses


def polyline_length(points: np.ndarray) -> float:
    if len(points) < 2:
        return 0.0
    d = np.diff(points[:, :2], axis=0)
    return float(np.hypot(d[:, 0], d[:, 1]).sum())


def nearest_index(poses: np.ndarray, x_m: float, y_m: float) -> int:
    """Index of the path pose nearest to a point."""
    d2 = (poses[:, 0] - x_m) ** 2 + (poses[:, 1] - y_m) ** 2
    return int(np.argmin(d2))


def path_blocked(
    costmap: Costmap,
    poses: np.ndarray,
    from_index: int = 0,
    unknown_blocks: bool = False,
) -> bool:
    """True if the path from ``from_index`` on crosses an inscribed or lethal cell.

    Poses outside the costmap are not judged (the local window sees only part of
    a long path); unknown cells block only when ``unknown_blocks``.
    """
    rest = poses[from_index:]
    if len(rest) == 0:
        return False
    geo = costmap.geometry
    row, col = geo.world_to_cell(rest[:, 0], rest[:, 1])
    inside = geo.contains(row, col)
    cost = costmap.cost[row[inside], col[inside]]
    blocked = (cost >= INSCRIBED) & (cost != NO_INFORMATION)
    if unknown_blocks:
        blocked |= cost == NO_INFORMATION
    return bool(blocked.any())
