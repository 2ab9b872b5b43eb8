"""The global planner: cost-aware A* / Dijkstra, coarse-to-fine on big grids.

Small grids are searched whole. On big ones (``hierarchical_min_cells``) a
graph over ``coarse_factor``² blocks is searched first (``coarse``), and the
fine search runs only in the corridor of blocks around the coarse path. The
fast whole-block graph is tried first; if its corridor holds no fine path, the
graph over connected pieces of blocks, which never misleads, decides. Output is
shortcut to any-angle segments (``smoothing``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from mecanav.se2 import Pose2

from .coarse import block_path, component_path, corridor_mask
from .costmap import INSCRIBED, MAX_NON_OBSTACLE, Costmap
from .errors import (
    GoalOccupied,
    InvalidInput,
    NoValidPathCouldBeFound,
    PlanningTimeout,
    StartOccupied,
)
from .path import Plan, densify, polyline_length, with_headings
from .search import GridGraph, GridPath
from .smoothing import shortcut
from .traversal import CostFactor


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

    def traversal(self, costmap: Costmap) -> CostFactor:
        """Each cell's traversal cost factor ``1 + w·cost/252``; ∞ where untraversable.

        Unknown cells cost as much as the most expensive free cell when
        ``allow_unknown``, else they are untraversable like inscribed and lethal.
        """
        return CostFactor(costmap.cost, self.cfg.cost_weight, self.cfg.allow_unknown)

    def path_cost(self, costmap: Costmap, poses: np.ndarray) -> float:
        """The traversal cost of the polyline ``poses`` (n, 3) on ``costmap``,
        as the search weighs it: each segment's length times the factor of the
        cell at its middle; ∞ when a segment crosses an untraversable cell
        (segments are about a cell long, as plans are)."""
        if len(poses) < 2:
            return 0.0
        geo = costmap.geometry
        xy = densify(np.asarray(poses)[:, :2], geo.resolution_m)
        middle = 0.5 * (xy[1:] + xy[:-1])
        row, col = geo.world_to_cell(middle[:, 0], middle[:, 1])
        if not geo.contains(row, col).all():
            return math.inf
        factor = self.traversal(costmap)[row, col]
        return float(np.sum(np.hypot(*np.diff(xy, axis=0).T) * factor))

    def plan(self, costmap: Costmap, start: Pose2, goal: Pose2) -> Plan:
        """The cheapest path from ``start`` to ``goal`` (poses in the costmap frame).

        Raises StartOccupied, GoalOccupied, NoValidPathCouldBeFound or
        PlanningTimeout.
        """
        t0 = self._clock() if self._clock else 0.0
        geo = costmap.geometry
        costmap = self._clear_robot_band(costmap, start)
        factor = self.traversal(costmap)
        s_cell = self._cell(costmap, start, factor, StartOccupied, "start")
        g_cell = self._cell(costmap, goal, factor, GoalOccupied, "goal")

        grid_path = None
        if factor.size >= self.cfg.hierarchical_min_cells:
            grid_path = self._coarse_to_fine(factor, s_cell, g_cell, geo, t0)
            if grid_path is None:
                raise NoValidPathCouldBeFound(
                    f"no traversable path from {start} to {goal} on the "
                    f"{geo.rows}×{geo.cols} costmap (coarse search)"
                )
        else:
            grid_path = self._search(None, factor, s_cell, g_cell, geo.resolution_m)
            if grid_path is None:
                raise NoValidPathCouldBeFound(
                    f"no traversable path from {start} to {goal} on the "
                    f"{geo.rows}×{geo.cols} costmap"
                )
        self._check_time(t0, "the search")

        cells = grid_path.cells
        if self.cfg.smooth:
            cells = cells[shortcut(cells, factor)]
        x, y = geo.cell_to_world(cells[:, 0], cells[:, 1])
        points = np.column_stack((x, y))
        points[0] = (start.x, start.y)
        points[-1] = (goal.x, goal.y)
        poses = with_headings(densify(points, geo.resolution_m), goal.yaw)
        poses.setflags(write=False)
        return Plan(
            poses=poses, cost=float(grid_path.cost), length_m=polyline_length(poses)
        )

    def _clear_robot_band(self, costmap: Costmap, start: Pose2) -> Costmap:
        """``costmap`` with the inscribed cells round a start that stands in
        them made passable (navfn's clearRobotCell, widened): the robot is
        there, so a mark beside it (a person waiting a step away, say) must
        not leave every plan failing with StartOccupied. Lethal cells stay.
        """
        geo = costmap.geometry
        row, col = (int(v) for v in geo.world_to_cell(start.x, start.y))
        inside = 0 <= row < geo.rows and 0 <= col < geo.cols
        if not inside or costmap.cost[row, col] != INSCRIBED:
            return costmap
        k = math.ceil(self.cfg.start_band_m / geo.resolution_m)
        r0, r1 = max(row - k, 0), min(row + k + 1, geo.rows)
        c0, c1 = max(col - k, 0), min(col + k + 1, geo.cols)
        rr, cc = np.mgrid[r0:r1, c0:c1]
        near = (rr - row) ** 2 + (cc - col) ** 2 <= k * k
        cost = costmap.cost.copy()
        window = cost[r0:r1, c0:c1]
        window[near & (window == INSCRIBED)] = MAX_NON_OBSTACLE
        return Costmap(cost=cost, geometry=geo)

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
    def _cell(costmap, pose, factor, error, what) -> tuple[int, int]:
        geo = costmap.geometry
        row, col = geo.world_to_cell(pose.x, pose.y)
        row, col = int(row), int(col)
        if not (0 <= row < geo.rows and 0 <= col < geo.cols):
            raise error(
                f"{what} ({pose.x:.3f}, {pose.y:.3f}) m is outside the costmap "
                f"({geo.rows}×{geo.cols} cells at {geo.resolution_m} m from "
                f"({geo.origin_x_m}, {geo.origin_y_m}))"
            )
        if not np.isfinite(factor[row, col]):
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

    def _coarse_to_fine(self, factor, s_cell, g_cell, geo, t0) -> GridPath | None:
        """Search the corridor of a coarse path; None when no path exists.

        Both coarse graphs are complete (a fine path always has a coarse one), so
        no coarse path means no path. The whole-block graph may still lead into
        a corridor without a fine path; the component graph then decides.
        """
        k = self.cfg.coarse_factor
        step = geo.resolution_m
        algorithm = self.cfg.algorithm
        blocked = 2.0 * (1.0 + self.cfg.cost_weight)
        blocks = block_path(factor, s_cell, g_cell, k, step, algorithm, blocked)
        self._check_time(t0, "the coarse search")
        if blocks is None:
            return None
        found = self._corridor_search(blocks, factor, s_cell, g_cell, step)
        self._check_time(t0, "the corridor search")
        if found is not None:
            return found
        blocks = component_path(factor, s_cell, g_cell, k, step, algorithm)
        self._check_time(t0, "the coarse search over block pieces")
        if blocks is None:
            return None
        return self._corridor_search(blocks, factor, s_cell, g_cell, step)

    def _corridor_search(self, blocks, factor, s_cell, g_cell, step):
        k = self.cfg.coarse_factor
        region = corridor_mask(blocks, self.cfg.corridor_radius_cells, k, factor.shape)
        # GridGraph drops the untraversable cells of the corridor itself.
        return self._search(region, factor, s_cell, g_cell, step)
