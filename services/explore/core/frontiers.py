"""Frontiers (free cells beside unknown ones), their gain and cost, the best one.

Yamauchi, "A frontier-based approach for autonomous exploration", CIRA 1997;
choosing by information gain against travel cost follows González-Baños &
Latombe, "Navigation strategies for exploring indoor environments", IJRR 2002.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse import csgraph

UNKNOWN = -1


class ExploreError(RuntimeError):
    pass


class RobotOutsideMap(ExploreError):
    pass


@dataclass(frozen=True)
class GridView:
    """An occupancy grid: ``cells`` (rows = y, int8: -1 unknown, 0..100),
    ``resolution_m`` per cell, ``origin_x``/``origin_y`` of cell (0, 0)'s corner.
    """

    cells: np.ndarray
    resolution_m: float
    origin_x: float = 0.0
    origin_y: float = 0.0

    def to_cell(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of the cell holding the point (x, y)."""
        return (
            math.floor((y - self.origin_y) / self.resolution_m),
            math.floor((x - self.origin_x) / self.resolution_m),
        )

    def to_point(self, row: float, col: float) -> tuple[float, float]:
        """(x, y) of the centre of cell (row, col)."""
        return (
            self.origin_x + (col + 0.5) * self.resolution_m,
            self.origin_y + (row + 0.5) * self.resolution_m,
        )


@dataclass(frozen=True)
class Frontier:
    """A cluster of frontier cells: where to go, and the figures that rank it."""

    goal_x: float
    goal_y: float
    goal_yaw: float
    cells: int
    gain_m2: float
    travel_m: float
    score: float


def frontier_mask(cells: np.ndarray, free_threshold: int) -> np.ndarray:
    """Free cells with at least one unknown 4-neighbour."""
    free = (cells >= 0) & (cells < free_threshold)
    cross = ndimage.generate_binary_structure(2, 1)
    return free & ndimage.binary_dilation(cells == UNKNOWN, structure=cross)


def _neighbour_pairs(rows: int, cols: int, dr: int, dc: int):
    """Slices (a, b) such that cell a[i] and b[i] are neighbours at (dr, dc)."""
    a = (slice(0, rows - dr), slice(max(0, -dc), cols - max(0, dc)))
    b = (slice(dr, rows), slice(max(0, dc), cols + min(0, dc)))
    return a, b


def travel_distances(
    grid: GridView, start: tuple[int, int], free_threshold: int, clearance_m: float
) -> np.ndarray:
    """Shortest 8-connected travel distance (m) from ``start`` over free cells,
    inf where unreachable.

    The robot moves only through cells that keep ``clearance_m`` from
    obstacles and unknown space, but may step from one onto any free cell:
    frontier cells border unknown space, so they lie inside that band. The
    start counts as passable (a robot beside a wall must be able to leave).
    """
    cells = grid.cells
    rows, cols = cells.shape
    r0, c0 = start
    if not (0 <= r0 < rows and 0 <= c0 < cols):
        raise RobotOutsideMap(f"robot cell {start} is outside the {rows} x {cols} grid")
    free = (cells >= 0) & (cells < free_threshold)
    clearance_m_of = ndimage.distance_transform_edt(free) * grid.resolution_m
    passable = free & (clearance_m_of >= clearance_m)
    passable[r0, c0] = True
    index = np.arange(cells.size).reshape(cells.shape)
    sources, targets, weights = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a, b = _neighbour_pairs(rows, cols, dr, dc)
        for frm, to in ((a, b), (b, a)):
            ok = passable[frm] & free[to]
            sources.append(index[frm][ok])
            targets.append(index[to][ok])
            weights.append(np.full(int(ok.sum()), math.hypot(dr, dc)))
    graph = sparse.csr_matrix(
        (np.concatenate(weights), (np.concatenate(sources), np.concatenate(targets))),
        shape=(cells.size, cells.size),
    )
    distance = csgraph.dijkstra(graph, indices=int(index[r0, c0]))
    return distance.reshape(cells.shape) * grid.resolution_m


def find_frontiers(
    grid: GridView,
    robot_x: float,
    robot_y: float,
    *,
    free_threshold: int = 25,
    min_cells: int = 8,
    clearance_m: float = 0.25,
    sensor_range_m: float = 3.0,
    gain_weight: float = 1.0,
    cost_weight: float = 1.0,
) -> list[Frontier]:
    """Reachable frontier clusters, best score first.

    A cluster's goal is its reachable cell nearest the cluster's centroid,
    facing the centroid of the unknown space within sensor range; its gain is
    the unknown area (m²) within ``sensor_range_m`` of that goal.
    """
    cells = grid.cells
    start = grid.to_cell(robot_x, robot_y)
    if not (0 <= start[0] < cells.shape[0] and 0 <= start[1] < cells.shape[1]):
        raise RobotOutsideMap(
            f"robot at ({robot_x:.2f}, {robot_y:.2f}) m, cell {start}, is outside "
            f"the {cells.shape[0]} x {cells.shape[1]} grid"
        )
    labels, count = ndimage.label(
        frontier_mask(cells, free_threshold), structure=np.ones((3, 3))
    )
    if count == 0:
        return []
    distance = travel_distances(grid, start, free_threshold, clearance_m)
    unknown = (cells == UNKNOWN).astype(float)
    radius = max(1, round(sensor_range_m / grid.resolution_m))
    yy, xx = np.mgrid[-radius : radius + 1, -radius : radius + 1]
    disc = (xx * xx + yy * yy <= radius * radius).astype(float)
    # Unknown area within range of every cell, and the first moments that
    # give the direction of that unknown area (for the goal's heading).
    gain = ndimage.convolve(unknown, disc, mode="constant") * grid.resolution_m**2
    moment_x = ndimage.convolve(unknown, disc * xx, mode="constant")
    moment_y = ndimage.convolve(unknown, disc * yy, mode="constant")
    frontiers = []
    for label in range(1, count + 1):
        rows, cols = np.nonzero(labels == label)
        if len(rows) < min_cells:
            continue
        reach = distance[rows, cols]
        reachable = np.isfinite(reach)
        if not reachable.any():
            continue
        rows, cols, reach = rows[reachable], cols[reachable], reach[reachable]
        nearest = int(np.argmin((rows - rows.mean()) ** 2 + (cols - cols.mean()) ** 2))
        r, c = int(rows[nearest]), int(cols[nearest])
        x, y = grid.to_point(r, c)
        # convolve flips the kernel, so the moments point away from the
        # unknown mass; negate them to face it.
        yaw = math.atan2(-moment_y[r, c], -moment_x[r, c])
        travel_m = float(reach[nearest])
        gain_m2 = float(gain[r, c])
        frontiers.append(
            Frontier(
                goal_x=x,
                goal_y=y,
                goal_yaw=yaw,
                cells=len(rows),
                gain_m2=gain_m2,
                travel_m=travel_m,
                score=gain_weight * gain_m2 - cost_weight * travel_m,
            )
        )
    frontiers.sort(key=lambda f: -f.score)
    return frontiers


def choose_frontier(
    frontiers: list[Frontier],
    blacklist: list[tuple[float, float]],
    blacklist_radius_m: float,
) -> Frontier | None:
    """The best frontier not within ``blacklist_radius_m`` of a failed goal."""
    for frontier in frontiers:
        if all(
            math.hypot(frontier.goal_x - bx, frontier.goal_y - by) > blacklist_radius_m
            for bx, by in blacklist
        ):
            return frontier
    return None
