"""Log-odds probability grid: ray insertion, bilinear lookup, occupancy export."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from services.slam.core.errors import GridError


def logodds(p: float) -> float:
    return math.log(p / (1.0 - p))


@dataclass(frozen=True, slots=True)
class GridUpdate:
    """Log-odds increments and clamps of one insertion (seed: free 0.4, hit 0.7).

    ``unknown_prob`` is what matching reads in never-observed cells: the lowest
    probability, as Cartographer does, so a scan is not drawn into unexplored
    space (with 0.5 it would score above observed free space, 0.4).
    """

    hit: float
    miss: float
    min: float
    max: float
    unknown_prob: float

    @staticmethod
    def from_probabilities(
        free: float, occupied: float, p_min: float, p_max: float
    ) -> GridUpdate:
        return GridUpdate(
            logodds(occupied), logodds(free), logodds(p_min), logodds(p_max), p_min
        )


@dataclass(frozen=True, slots=True)
class MapGrid:
    """A ROS-style occupancy grid: ``cells[row, col]`` -1 unknown, 0..100 occupied %.

    Row 0 is the bottom row (smallest y); ``origin_x/y`` is the world position
    of the lower-left corner of cell (0, 0), metres, in the map frame.
    """

    cells: np.ndarray
    resolution_m: float
    origin_x_m: float
    origin_y_m: float


class ProbabilityGrid:
    """A square-celled grid of log-odds with a cached probability view.

    Cell ``(row, col)`` covers ``[origin + col * res, origin + (col + 1) * res)``
    in x and likewise in y. ``prob`` holds ``update.unknown_prob`` in cells never
    observed (their log-odds stay exactly 0).
    """

    def __init__(
        self,
        shape: tuple[int, int],
        resolution_m: float,
        origin_x_m: float,
        origin_y_m: float,
        update: GridUpdate,
    ) -> None:
        if shape[0] <= 0 or shape[1] <= 0 or resolution_m <= 0:
            raise GridError(
                f"grid shape and resolution must be positive, got {shape} and "
                f"{resolution_m} m in ProbabilityGrid"
            )
        self.resolution_m = float(resolution_m)
        self.origin = np.array([origin_x_m, origin_y_m], dtype=np.float64)
        self.update = update
        self.logodds = np.zeros(shape, dtype=np.float32)
        self.prob = np.full(shape, update.unknown_prob, dtype=np.float32)
        self._slot = np.zeros(shape[0] * shape[1], dtype=np.int64)
        self.known_min = np.array([shape[0], shape[1]])
        self.known_max = np.array([-1, -1])

    @property
    def shape(self) -> tuple[int, int]:
        return self.logodds.shape

    def to_cells(self, points: np.ndarray) -> np.ndarray:
        """Continuous cell coordinates ``(col, row)`` of world points; centres are
        integers."""
        return (points - self.origin) / self.resolution_m - 0.5

    def insert(self, origin_xy: np.ndarray, endpoints: np.ndarray) -> None:
        """Insert one scan: a hit at each endpoint, a miss in every cell a ray
        crosses before it. Each cell is updated at most once per scan.

        Parameters
        ----------
        origin_xy : (2,) sensor position in the grid frame, m.
        endpoints : (N, 2) beam endpoints in the grid frame, m.
        """
        rows, cols = self.shape
        res = self.resolution_m
        hit_rc = np.floor((endpoints - self.origin) / res).astype(np.int64)
        inside = (
            (hit_rc[:, 0] >= 0)
            & (hit_rc[:, 0] < cols)
            & (hit_rc[:, 1] >= 0)
            & (hit_rc[:, 1] < rows)
        )
        hit_flat = hit_rc[inside, 1] * cols + hit_rc[inside, 0]
        # Rays sampled at half a cell: every crossed cell gets at least one sample.
        delta = endpoints - origin_xy
        length = np.hypot(delta[:, 0], delta[:, 1])
        step = 0.5 * res
        n = np.ceil(length / step).astype(np.int64)
        total = int(n.sum())
        if total > 0:
            ray = np.repeat(np.arange(len(n)), n)
            first = np.cumsum(n) - n
            frac = (
                (np.arange(total) - first[ray]) * step / np.maximum(length[ray], 1e-9)
            )
            ox = (origin_xy[0] - self.origin[0]) / res
            oy = (origin_xy[1] - self.origin[1]) / res
            cx = np.floor(ox + frac * (delta[ray, 0] / res)).astype(np.int64)
            cy = np.floor(oy + frac * (delta[ray, 1] / res)).astype(np.int64)
            ok = (cx >= 0) & (cx < cols) & (cy >= 0) & (cy < rows)
            miss_flat = cy[ok] * cols + cx[ok]
        else:
            miss_flat = np.empty(0, dtype=np.int64)
        miss_unique = self._unique(miss_flat)
        hit_unique = self._unique(hit_flat)
        if len(hit_unique):
            # A cell hit by this scan is not also cleared by it.
            slot = self._slot
            slot[miss_unique] = 1
            slot[hit_unique] = 0
            miss_unique = miss_unique[slot[miss_unique] == 1]
        lo = self.logodds.reshape(-1)
        pr = self.prob.reshape(-1)
        u = self.update
        lo[miss_unique] = np.maximum(lo[miss_unique] + u.miss, u.min)
        lo[hit_unique] = np.minimum(lo[hit_unique] + u.hit, u.max)
        touched = np.concatenate([miss_unique, hit_unique])
        if len(touched):
            pr[touched] = 1.0 / (1.0 + np.exp(-lo[touched]))
            r = touched // cols
            c = touched % cols
            self.known_min = np.minimum(self.known_min, [r.min(), c.min()])
            self.known_max = np.maximum(self.known_max, [r.max(), c.max()])

    def _unique(self, flat: np.ndarray) -> np.ndarray:
        """Each index of ``flat`` once, without sorting: the position that wins
        the scatter into a scratch array stands for its duplicates."""
        if len(flat) == 0:
            return flat
        slot = self._slot
        order = np.arange(len(flat), dtype=np.int64)
        slot[flat] = order
        return flat[slot[flat] == order]

    @staticmethod
    def from_arrays(
        logodds: np.ndarray,
        prob: np.ndarray,
        resolution_m: float,
        origin_xy: np.ndarray,
        update: GridUpdate,
        known_min: np.ndarray,
        known_max: np.ndarray,
    ) -> ProbabilityGrid:
        """A grid holding copies of ``logodds``, its cached ``prob`` and the
        (row, col) window of cells ever updated, as a saved session stores them."""
        logodds = np.asarray(logodds, dtype=np.float32)
        prob = np.asarray(prob, dtype=np.float32)
        if logodds.ndim != 2 or prob.shape != logodds.shape:
            raise GridError(
                "expected 2-D logodds and prob of one shape, got "
                f"{logodds.shape} and {prob.shape} in ProbabilityGrid.from_arrays"
            )
        out = ProbabilityGrid(
            logodds.shape,
            resolution_m,
            float(origin_xy[0]),
            float(origin_xy[1]),
            update,
        )
        out.logodds = logodds.copy()
        out.prob = prob.copy()
        out.known_min = np.array(known_min, dtype=np.int64).reshape(2)
        out.known_max = np.array(known_max, dtype=np.int64).reshape(2)
        return out

    def cropped(self) -> ProbabilityGrid:
        """A copy trimmed to the cells ever updated (plus a one-cell border)."""
        if self.known_max[0] < 0:
            return self
        r0, c0 = np.maximum(self.known_min - 1, 0)
        r1, c1 = np.minimum(self.known_max + 2, self.shape)
        out = ProbabilityGrid(
            (int(r1 - r0), int(c1 - c0)),
            self.resolution_m,
            float(self.origin[0] + c0 * self.resolution_m),
            float(self.origin[1] + r0 * self.resolution_m),
            self.update,
        )
        out.logodds = self.logodds[r0:r1, c0:c1].copy()
        out.prob = self.prob[r0:r1, c0:c1].copy()
        out._slot = np.zeros(0, dtype=np.int64)
        out.known_min = np.array([0, 0])
        out.known_max = np.array([r1 - r0 - 1, c1 - c0 - 1])
        return out
