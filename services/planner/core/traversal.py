"""Traversal cost factors per cell, read on demand through a 256-entry table."""

from __future__ import annotations

import numpy as np

from .costmap import INSCRIBED, LETHAL, MAX_NON_OBSTACLE, NO_INFORMATION


class CostFactor:
    """``factor[key]`` is ``table[cost[key]]``: 1 + w·cost/252, ∞ where blocked.

    Big grids are never converted whole: the planner reads only the cells it
    needs (block borders, a corridor, sampled lines).
    """

    def __init__(self, cost: np.ndarray, cost_weight: float, allow_unknown: bool):
        levels = np.arange(256, dtype=np.float32)
        levels[NO_INFORMATION] = MAX_NON_OBSTACLE
        table = 1.0 + np.float32(cost_weight) * levels / np.float32(MAX_NON_OBSTACLE)
        table[INSCRIBED:NO_INFORMATION] = np.inf
        if not allow_unknown:
            table[NO_INFORMATION] = np.inf
        self.table = table
        self.cost = cost

    @property
    def shape(self) -> tuple[int, int]:
        return self.cost.shape

    @property
    def size(self) -> int:
        return self.cost.size

    def __getitem__(self, key) -> np.ndarray:
        return self.table[self.cost[key]]

    def padded(self, k: int) -> CostFactor:
        """The same factors on a grid grown to whole ``k × k`` blocks (blocked)."""
        rows, cols = self.cost.shape
        rb, cb = -(-rows // k), -(-cols // k)
        if (rb * k, cb * k) == (rows, cols):
            return self
        cost = np.full((rb * k, cb * k), LETHAL, dtype=np.uint8)
        cost[:rows, :cols] = self.cost
        out = CostFactor.__new__(CostFactor)
        out.table, out.cost = self.table, cost
        return out
