"""The global planner: cost-aware A* / Dijkstra, coarse-to-fine on big grids.

Small grids are searched whole. On big ones (``hierarchical_min_cells``) a
coarse grid of ``coarse_factor``² blocks is searched first; a coarse node is a
block with any traversable cell, and two blocks connect only where traversable
fine cells touch across their shared border, so a wall's inscribed band (wider
than a block) cannot leak. The fine search then runs in the corridor of blocks
around the coarse path, widening to the whole grid if the corridor holds no path.
Output is shortcut to any-angle segments (``smoothing``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy import ndimage

from .costmap import INSCRIBED, MAX_NON_OBSTACLE, NO_INFORMATION, Costmap
from .errors import (
    GoalOccupied,
    InvalidInput,
    NoValidPathCouldBeFound,
    PlanningTimeout,
    StartOccupied,
)
from .geometry import Pose2D
from .path import Plan, densify, polyline_length, with_headings
from .search import _MOVES, GridGraph, GridPath
from .smoothing import shortcut


class GlobalPlanner:
    """Plans from a start to a goal pose over a ``Costmap``.

    Parameters
    ----------
    cfg : a ``GlobalPlannerConfig`` (algorithm, cost_weight, allow_unknown,
        hierarchical_min_cells, coarse_factor, corridor_radius_cells, smooth,
        timeout_s).
    clock : seconds from any origin; when given, planning raises
        ``PlanningTimeout`` between stages once ``timeout_s`` has passed.
    """

    def __init__(self, cfg, clock: Callable[[], float] | None = None) -> None:
        if cfg.algorithm not in ("astar", "dijkstra"):
            raise InvalidInput(
                f"planner algorithm must be 'astar' or 'dijkstra', got "
                f"{cfg.algorithm!r}"
            )
        self.cfg = cfg
        self._clock = clock

    def traversal(self, costmap: Costmap) -> tuple[np.ndarray, np.ndarray]:
        """Where the robot may be (bool) and each cell's cost factor (≥ 1)."""
        cost = costmap.cost
        unknown = cost == NO_INFORMATION
        passable = cost < INSCRIBED
        effective = cost.astype(np.float64)
        if self.cfg.allow_unknown:
            passable |= unknown
            effective[unknown] = MAX_NON_OBSTACLE
        factor = 1.0 + self.cfg.cost_weight * effective / MAX_NON_OBSTACLE
        return passable, factor

    def plan(self, costmap: Costmap, start: Pose2D, goal: Pose2D) -> Plan:
        """The cheapest path from ``start`` to ``goal`` (poses in the costmap frame).

        Raises StartOccupied, GoalOccupied, NoValidPathCouldBeFound or
        PlanningTimeout.
        """
        t0 = self._clock() if self._clock else 0.0
        geo = costmap.geometry
        passable, factor = self.traversal(costmap)
        s_cell = self._cell(costmap, start, passable, StartOccupied, "start")
        g_cell = self._cell(costmap, goal, passable, GoalOccupied, "goal")

        grid_path = None
        if passable.size >= self.cfg.hierarchical_min_cells:
            coarse = self._coarse_corridor(passable, factor, s_cell, g_cell, geo)
            self._check_time(t0, "the coarse search")
            if coarse is None:
                raise NoValidPathCouldBeFound(
                    f"no path from {start} to {goal}: the coarse grid "
                    f"(factor {self.cfg.coarse_factor}) does not connect them"
                )
            radius = self.cfg.corridor_radius_cells
            for attempt_radius in (radius, 4 * radius):
                region = self._corridor_mask(coarse, attempt_radius, passable.shape)
                grid_path = self._search(
                    passable & region, factor, s_cell, g_cell, geo.resolution_m
                )
                self._check_time(t0, "the corridor search")
                if grid_path is not None:
                    break
        if grid_path is None:
            grid_path = self._search(
                passable, factor, s_cell, g_cell, geo.resolution_m
            )
            if grid_path is None:
                raise NoValidPathCouldBeFound(
                    f"no traversable path from {start} to {goal} on the "
                    f"{geo.rows}×{geo.cols} costmap"
                )
            self._check_time(t0, "the full search")

        cells = grid_path.cells
        if self.cfg.smooth:
            cells = cells[shortcut(cells, factor, passable)]
        x, y = geo.cell_to_world(cells[:, 0], cells[:, 1])
        points = np.column_stack((x, y))
        points[0] = (start.x, start.y)
        points[-1] = (goal.x, goal.y)
        poses = with_headings(densify(points, geo.resolution_m), goal.yaw)
        poses.setflags(write=False)
        return Plan(
            poses=poses, cost=float(grid_path.cost), length_m=polyline_length(poses)
        )

    def _check_time(self, t0: float, stage: str) -> None:
        if self._clock is None:
            return
        elapsed = self._clock() - t0
        if elapsed > self.cfg.timeout_s:
            raise PlanningTimeout(
                f"planning took {elapsed:.3f} s after {stage}, budget "
                f"{self.cfg.timeout_s} s"
            )

    @staticmethod
    def _cell(costmap, pose, passable, error, what) -> tuple[int, int]:
        geo = costmap.geometry
        row, col = geo.world_to_cell(pose.x, pose.y)
        row, col = int(row), int(col)
        if not geo.contains(np.array(row), np.array(col)):
            raise error(
                f"{what} ({pose.x:.3f}, {pose.y:.3f}) m is outside the costmap "
                f"({geo.rows}×{geo.cols} cells at {geo.resolution_m} m from "
                f"({geo.origin_x_m}, {geo.origin_y_m}))"
            )
        if not passable[row, col]:
            raise error(
                f"{what} ({pose.x:.3f}, {pose.y:.3f}) m is in cell ({row}, {col}) "
                f"of cost {costmap.cost[row, col]}; expected a traversable cell "
                f"(cost < {INSCRIBED})"
            )
        return row, col

    def _search(self, nodes, factor, s_cell, g_cell, step_m) -> GridPath | None:
        graph = GridGraph(nodes, factor, step_m)
        return graph.shortest_path(
            graph.node(*s_cell), graph.node(*g_cell), self.cfg.algorithm
        )

    def _coarse_corridor(self, passable, factor, s_cell, g_cell, geo):
        """The coarse path's blocks (n, 2) as (row, col), or None."""
        k = self.cfg.coarse_factor
        rows, cols = passable.shape
        rb, cb = -(-rows // k), -(-cols // k)
        p = np.zeros((rb * k, cb * k), dtype=bool)
        p[:rows, :cols] = passable
        f = np.zeros(p.shape)
        f[:rows, :cols] = np.where(passable, factor, 0.0)
        blocks = p.reshape(rb, k, cb, k)
        count = blocks.sum(axis=(1, 3))
        nodes = count > 0
        mean_factor = np.where(
            nodes, f.reshape(rb, k, cb, k).sum(axis=(1, 3)) / np.maximum(count, 1), 1.0
        )
        # Crossings between neighbouring blocks, judged on the fine cells.
        east = np.zeros((rb, cb), dtype=bool)
        east[:, :-1] = (p[:, k - 1 : -1 : k] & p[:, k::k]).reshape(rb, k, cb - 1).any(1)
        south = np.zeros((rb, cb), dtype=bool)
        south[:-1, :] = (
            (p[k - 1 : -1 : k, :] & p[k::k, :]).reshape(rb - 1, cb, k).any(2)
        )
        se = np.zeros((rb, cb), dtype=bool)
        se[:-1, :-1] = p[k - 1 : -1 : k, k - 1 : -1 : k] & p[k::k, k::k]
        sw = np.zeros((rb, cb), dtype=bool)
        sw[:-1, 1:] = p[k - 1 : -1 : k, k : -1 : k] & p[k::k, k - 1 : -1 : k]
        edge_ok = []
        for dr, dc in _MOVES:
            edge_ok.append(_crossing(dr, dc, east, south, se, sw))
        graph = GridGraph(nodes, mean_factor, geo.resolution_m * k, edge_ok)
        path = graph.shortest_path(
            graph.node(s_cell[0] // k, s_cell[1] // k),
            graph.node(g_cell[0] // k, g_cell[1] // k),
            self.cfg.algorithm,
        )
        if path is None:
            return None
        return path.cells

    def _corridor_mask(self, blocks, radius, shape) -> np.ndarray:
        k = self.cfg.coarse_factor
        rows, cols = shape
        rb, cb = -(-rows // k), -(-cols // k)
        coarse = np.zeros((rb, cb), dtype=bool)
        coarse[blocks[:, 0], blocks[:, 1]] = True
        coarse = ndimage.binary_dilation(
            coarse, structure=np.ones((3, 3), dtype=bool), iterations=radius
        )
        return np.repeat(np.repeat(coarse, k, axis=0), k, axis=1)[:rows, :cols]


def _crossing(dr, dc, east, south, se, sw) -> np.ndarray:
    """Whether the move (dr, dc) out of each block crosses into its neighbour."""
    if dr == 0:
        return east if dc == 1 else np.roll(east, 1, axis=1)
    if dc == 0:
        return south if dr == 1 else np.roll(south, 1, axis=0)
    if dr == 1:
        return se if dc == 1 else sw
    # North-west out of (i, j) is south-east out of (i-1, j-1), and so on.
    if dc == -1:
        return np.roll(np.roll(se, 1, axis=0), 1, axis=1)
    return np.roll(np.roll(sw, 1, axis=0), -1, axis=1)
