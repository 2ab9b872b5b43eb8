"""Shortest paths on 8-connected grids: A* and Dijkstra over scipy's csgraph.

The grid becomes a CSR graph with eight slots per node; moves that leave the
node set get weight ∞ (scipy never relaxes them). Dijkstra is
``scipy.sparse.csgraph.dijkstra``. A* is the same search on reduced weights
``w'(u, v) = w(u, v) − h(u) + h(v)`` with the octile heuristic h, which is
consistent, so ``w' ≥ 0`` and Dijkstra on ``w'`` expands nodes in A*'s order
(Hart, Nilsson & Raphael 1968; e.g. Goldberg & Harrelson 2005, §3). scipy's
``limit`` stops it at an f-bound; the bound is raised geometrically until the
goal is settled, so A* touches only nodes with f ≤ the optimal cost (× 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

# The eight moves, sorted by flat offset so each CSR row is in index order.
_MOVES = np.array(
    [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]
)
_MOVE_LENGTH = np.hypot(_MOVES[:, 0], _MOVES[:, 1])
_A_STAR_ROUNDS = 6


@dataclass(frozen=True, slots=True)
class GridPath:
    """Cells (n, 2) as (row, col) from start to goal and the path's cost."""

    cells: np.ndarray
    cost: float


class GridGraph:
    """The 8-connected graph over ``nodes`` of a grid with per-cell cost factors
    (``nodes`` None: every cell; cells with an infinite factor are never nodes).

    A step between neighbours u, v costs ``length · step_m · (f(u) + f(v)) / 2``.
    ``edge_ok[k]`` (optional, shape of the grid) says whether move ``_MOVES[k]``
    out of a cell is allowed beyond both cells being nodes.
    """

    def __init__(
        self,
        nodes: np.ndarray | None,
        factor: np.ndarray,
        step_m: float,
        edge_ok: list[np.ndarray] | None = None,
    ) -> None:
        rows, cols = factor.shape
        self.shape = (rows, cols)
        self.step_m = step_m
        # Nodes are the cells of ``nodes`` (all when None) with a finite factor.
        if nodes is None:
            flat = np.flatnonzero(np.isfinite(factor[:, :]))
        else:
            flat = np.flatnonzero(nodes)
        rows_all = (flat // cols).astype(np.int32)
        cols_all = (flat % cols).astype(np.int32)
        f_all = factor[rows_all, cols_all]
        finite = np.isfinite(f_all)
        self.rows, self.cols = rows_all[finite], cols_all[finite]
        self.n = self.rows.size
        f_node = f_all[finite].astype(np.float64)
        index = np.full((rows + 2, cols + 2), -1, dtype=np.int32)
        index[self.rows + 1, self.cols + 1] = np.arange(self.n, dtype=np.int32)
        self.index = index[1:-1, 1:-1]
        padded_flat = (self.rows + 1) * (cols + 2) + (self.cols + 1)
        offsets = _MOVES[:, 0] * (cols + 2) + _MOVES[:, 1]
        neighbour = index.ravel()[padded_flat[:, None] + offsets[None, :]]
        missing = neighbour < 0
        if edge_ok is not None:
            for k, ok in enumerate(edge_ok):
                missing[:, k] |= ~ok[self.rows, self.cols]
        safe = np.where(missing, 0, neighbour)
        weight = _MOVE_LENGTH[None, :] * step_m * 0.5 * (f_node[:, None] + f_node[safe])
        weight[missing] = np.inf
        self_index = np.arange(self.n, dtype=np.int32)[:, None]
        neighbour = np.where(missing, self_index, neighbour)
        self._neighbour = neighbour
        self._weight = weight
        self._indptr = np.arange(0, 8 * self.n + 1, 8, dtype=np.int32)

    def node(self, row: int, col: int) -> int:
        """The node id of a cell, or -1."""
        return int(self.index[row, col])

    def _matrix(self, weight: np.ndarray) -> csr_matrix:
        return csr_matrix(
            (weight.ravel(), self._neighbour.ravel(), self._indptr),
            shape=(self.n, self.n),
        )

    def distance_field(self, source: int) -> np.ndarray:
        """Path cost from ``source`` to every cell of the grid (∞ off the graph)."""
        dist = dijkstra(self._matrix(self._weight), indices=source)
        field = np.full(self.shape, np.inf)
        field[self.rows, self.cols] = dist
        return field

    def _octile(self, goal: int) -> np.ndarray:
        return octile(
            self.rows, self.cols, self.rows[goal], self.cols[goal], self.step_m
        )

    def shortest_path(self, start: int, goal: int, algorithm: str) -> GridPath | None:
        """The cheapest path between two nodes, or None when none exists."""
        h = self._octile(goal) if algorithm == "astar" else None
        found = cheapest(
            self._indptr,
            self._neighbour.ravel(),
            self._weight.ravel(),
            np.repeat(np.arange(self.n), 8),
            h,
            start,
            goal,
            self.step_m,
        )
        if found is None:
            return None
        ids, cost = found
        cells = np.column_stack((self.rows[ids], self.cols[ids])).astype(np.int64)
        return GridPath(cells=cells, cost=cost)


def octile(rows, cols, goal_row, goal_col, step_m: float) -> np.ndarray:
    """Octile distance (metres) from cells to a goal cell on a grid of ``step_m``."""
    dr = np.abs(np.asarray(rows, dtype=np.float64) - goal_row)
    dc = np.abs(np.asarray(cols, dtype=np.float64) - goal_col)
    return step_m * (np.maximum(dr, dc) + (math.sqrt(2.0) - 1.0) * np.minimum(dr, dc))


def cheapest(
    indptr: np.ndarray,
    indices: np.ndarray,
    weight: np.ndarray,
    source: np.ndarray,
    h: np.ndarray | None,
    start: int,
    goal: int,
    step_m: float,
) -> tuple[np.ndarray, float] | None:
    """Node ids of the cheapest path in a CSR graph and its cost, or None.

    ``source[e]`` is edge e's tail; ``h`` (consistent, per node) turns Dijkstra
    into A* by reduced weights, stopped at a geometrically growing f-bound.
    """
    n = len(indptr) - 1
    if h is None:
        graph = csr_matrix((weight, indices, indptr), shape=(n, n))
        dist, pred = dijkstra(graph, indices=start, return_predecessors=True)
        if not np.isfinite(dist[goal]):
            return None
        return _trace(pred, start, goal), float(dist[goal])
    reduced = weight - h[source] + h[indices]
    np.maximum(reduced, 0.0, out=reduced)
    graph = csr_matrix((reduced, indices, indptr), shape=(n, n))
    bound = 0.5 * h[start] + 4.0 * step_m
    for round_ in range(_A_STAR_ROUNDS + 1):
        limit = bound * 2.0**round_ if round_ < _A_STAR_ROUNDS else np.inf
        dist, pred = dijkstra(
            graph, indices=start, return_predecessors=True, limit=limit
        )
        if np.isfinite(dist[goal]):
            cost = float(dist[goal] + h[start] - h[goal])
            return _trace(pred, start, goal), cost
    return None


def _trace(pred: np.ndarray, start: int, goal: int) -> np.ndarray:
    chain = [goal]
    node = goal
    while node != start:
        node = int(pred[node])
        chain.append(node)
    return np.array(chain[::-1])
