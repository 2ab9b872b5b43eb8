"""``mecanav bench planner``: global planning and controller cycle times.

Maps are generated office floors (rooms off corridors, 1 m doors, furniture);
start/goal pairs are drawn with a seeded RNG among free cells far apart.
"""

from __future__ import annotations

import math
import time

import numpy as np

from mecanav.benchmark import Metric, Progress
from mecanav.robot import RobotDescription
from services.planner.config import PlannerConfig


def office_map(
    size_cells: int, resolution_m: float, rng: np.random.Generator
) -> np.ndarray:
    """An int8 occupancy grid (0 free, 100 wall) of rooms off a corridor grid."""
    occ = np.zeros((size_cells, size_cells), dtype=np.int8)
    wall = max(1, round(0.1 / resolution_m))
    door = round(1.0 / resolution_m)
    room = round(5.0 / resolution_m)
    occ[:wall, :] = occ[-wall:, :] = occ[:, :wall] = occ[:, -wall:] = 100
    for i, pos in enumerate(range(room, size_cells - wall, room)):
        occ[pos : pos + wall, :] = 100
        occ[:, pos : pos + wall] = 100
        del i
    # A door in every wall segment between two room corners.
    lines = list(range(room, size_cells - wall, room))
    edges = [wall, *lines, size_cells - wall]
    for pos in lines:
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            if b - a <= door + 2 * wall:
                continue
            start = int(rng.integers(a + wall, b - door - wall + 1))
            occ[pos : pos + wall, start : start + door] = 0
            start = int(rng.integers(a + wall, b - door - wall + 1))
            occ[start : start + door, pos : pos + wall] = 0
    # Furniture: boxes of 0.4..1.2 m, a few per room.
    n_boxes = max(1, (size_cells // room) ** 2 * 2)
    side = rng.integers(round(0.4 / resolution_m), round(1.2 / resolution_m), (n_boxes, 2))
    corner = rng.integers(0, size_cells, (n_boxes, 2))
    for (r, c), (h, w) in zip(corner, side, strict=True):
        occ[r : r + h, c : c + w] = 100
    return occ
