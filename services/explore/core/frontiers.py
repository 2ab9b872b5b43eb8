"""Frontiers (free cells beside unknown ones), their gain and cost, the best one.

Yamauchi, "A frontier-based approach for autonomous exploration", CIRA 1997;
choosing by information gain against travel cost follows González-Baños &
Latombe, "Navigation strategies for exploring indoor environments", IJRR 2002.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import ndimage, signal, sparse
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
    """Shortest 8-connected travel distance (m) from ``start`` through cells
    that keep ``clearance_m`` from obstacles and unknown space; inf elsewhere.

    Free cells within ``clearance_m`` of the start count as passable too: a
    robot that stopped beside a wall (or beside unknown space, as it does at
    a frontier) must be able to leave the way it came.
    """
    cells = grid.cells
    rows, cols = cells.shape
    r0, c0 = start
    if not (0 <= r0 < rows and 0 <= c0 < cols):
        raise RobotOutsideMap(f"robot cell {start} is outside the {rows} x {cols} grid")
    free = (cells >= 0) & (cells < free_threshold)
    passable = free & (
        ndimage.distance_transform_edt(free) * grid.resolution_m >= clearance_m
    )
    reach = math.ceil(clearance_m / grid.resolution_m)
    near_r = slice(max(0, r0 - reach), min(rows, r0 + reach + 1))
    near_c = slice(max(0, c0 - reach), min(cols, c0 + reach + 1))
    rr, cc = np.mgrid[near_r, near_c]
    around = (rr - r0) ** 2 + (cc - c0) ** 2 <= reach * reach
    passable[near_r, near_c] |= free[near_r, near_c] & around
    passable[r0, c0] = True
    index = np.arange(cells.size).reshape(cells.shape)
    sources, targets, weights = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a, b = _neighbour_pairs(rows, cols, dr, dc)
        ok = passable[a] & passable[b]
        for frm, to in ((a, b), (b, a)):
            sources.append(index[frm][ok])
            targets.append(index[to][ok])
            weights.append(np.full(int(ok.sum()), math.hypot(dr, dc)))
    graph = sparse.csr_matrix(
        (np.concatenate(weights), (np.concatenate(sources), np.concatenate(targets))),
        shape=(cells.size, cells.size),
    )
    distance = csgraph.dijkstra(graph, indices=int(index[r0, c0]))
    return distance.reshape(cells.shape) * grid.resolution_m


def _correlate(image: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """``ndimage.correlate(image, kernel, mode="constant")`` for an odd kernel,
    through the FFT: the sensor-range disc is ~120 cells wide, where the direct
    sum takes seconds per map and the FFT milliseconds."""
    return signal.fftconvolve(image, kernel[::-1, ::-1], mode="same")


def find_frontiers(
    grid: GridView,
    robot_x: float,
    robot_y: float,
    *,
    free_threshold: int = 25,
    min_cells: int = 8,
    clearance_m: float = 0.25,
    approach_m: float = 1.0,
    sensor_range_m: float = 3.0,
    gain_weight: float = 1.0,
    cost_weight: float = 1.0,
    avoid: Sequence[tuple[float, float]] = (),
    avoid_radius_m: float = 0.5,
    occupied_threshold: int = 65,
) -> list[Frontier]:
    """Reachable frontier clusters, best score first.

    Goals are never within ``avoid_radius_m`` of an ``avoid`` point (goals
    reached or abandoned before): one cluster can outline most of a room,
    and once the robot stands at its nearest approach cell the next goal must
    come from another part of it. Cells between ``free_threshold`` and
    ``occupied_threshold`` (seen once or twice, at the edge of the lidar's
    range) count as unknown: SLAM's live map rings its free space with them,
    and a frontier must border them to be found.

    Frontier cells border unknown space, so the robot cannot always stand on
    them with its clearance: a cluster's goal is the reachable cell within
    ``approach_m`` of the cluster that is closest to it (then the shortest to
    reach), facing the centroid of the unknown space in sensor range. Its
    gain is the unknown area (m²) within ``sensor_range_m`` of the goal.
    """
    cells = np.where(
        (grid.cells >= free_threshold) & (grid.cells < occupied_threshold),
        np.int8(UNKNOWN),
        grid.cells,
    )
    grid = GridView(cells, grid.resolution_m, grid.origin_x, grid.origin_y)
    rows_n, cols_n = cells.shape
    start = grid.to_cell(robot_x, robot_y)
    if not (0 <= start[0] < rows_n and 0 <= start[1] < cols_n):
        raise RobotOutsideMap(
            f"robot at ({robot_x:.2f}, {robot_y:.2f}) m, cell {start}, is outside "
            f"the {rows_n} x {cols_n} grid"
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
    gain = _correlate(unknown, disc) * grid.resolution_m**2
    # First moments of the unknown cells in range: the direction to look in.
    toward_x = _correlate(unknown, disc * xx)
    toward_y = _correlate(unknown, disc * yy)
    pad = math.ceil(approach_m / grid.resolution_m) + 1
    frontiers = []
    for label, box in enumerate(ndimage.find_objects(labels), start=1):
        cluster = labels[box] == label
        size = int(cluster.sum())
        if size < min_cells:
            continue
        # A window around the cluster, wide enough to hold its approach cells.
        r_lo, r_hi = max(0, box[0].start - pad), min(rows_n, box[0].stop + pad)
        c_lo, c_hi = max(0, box[1].start - pad), min(cols_n, box[1].stop + pad)
        in_window = labels[r_lo:r_hi, c_lo:c_hi] == label
        to_cluster_m = ndimage.distance_transform_edt(~in_window) * grid.resolution_m
        travel = distance[r_lo:r_hi, c_lo:c_hi]
        candidates = np.isfinite(travel) & (to_cluster_m <= approach_m)
        for ax, ay in avoid:
            ar, ac = grid.to_cell(ax, ay)
            rr, cc = np.ogrid[r_lo:r_hi, c_lo:c_hi]
            near = (rr - ar) ** 2 + (cc - ac) ** 2
            candidates &= near * grid.resolution_m**2 > avoid_radius_m**2
        if not candidates.any():
            continue
        rank = np.where(candidates, to_cluster_m + 1e-3 * travel, np.inf)
        r_in, c_in = np.unravel_index(int(np.argmin(rank)), rank.shape)
        r, c = int(r_in) + r_lo, int(c_in) + c_lo
        x, y = grid.to_point(r, c)
        travel_m = float(distance[r, c])
        gain_m2 = float(gain[r, c])
        frontiers.append(
            Frontier(
                goal_x=x,
                goal_y=y,
                goal_yaw=math.atan2(toward_y[r, c], toward_x[r, c]),
                cells=size,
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
