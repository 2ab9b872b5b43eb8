"""Any-angle output: line-of-sight shortcuts that never raise a path's cost.

From each anchor the farthest later cell is chosen whose straight segment
crosses only traversable cells and costs no more than the grid path it
replaces (the cost integral sampled once a cell). This is the
post-smoothing of Theta*'s authors' "A* PS" (Daniel, Nash, Koenig & Felner
2010, §3), made cost-aware.
"""

from __future__ import annotations

import numpy as np

from .traversal import CostFactor

# Candidate look-ahead offsets along the path: dense near, geometric far.
_GROWTH = 1.25


def _candidates(anchor: int, last: int) -> np.ndarray:
    span = last - anchor
    offsets = np.unique(
        np.round(_GROWTH ** np.arange(int(np.log(max(span, 2)) / np.log(_GROWTH)) + 2))
    ).astype(np.int64)
    offsets = offsets[offsets <= span]
    return np.unique(np.append(anchor + offsets, last))


def shortcut(cells: np.ndarray, factor: CostFactor) -> np.ndarray:
    """Indices into ``cells`` of the kept waypoints (first and last included).

    Parameters
    ----------
    cells : (n, 2) int grid path as (row, col).
    factor : per-cell traversal cost factor (≥ 1, ∞ where untraversable).
    """
    n = len(cells)
    if n <= 2:
        return np.arange(n)
    rc = cells.astype(np.float64)
    step = np.hypot(*np.diff(rc, axis=0).T)
    f = factor[cells[:, 0], cells[:, 1]].astype(np.float64)
    edge_cost = step * 0.5 * (f[:-1] + f[1:])
    prefix = np.concatenate(([0.0], np.cumsum(edge_cost)))
    keep = [0]
    anchor = 0
    while anchor < n - 1:
        cand = _candidates(anchor, n - 1)
        delta = rc[cand] - rc[anchor]
        length = np.hypot(delta[:, 0], delta[:, 1])
        samples = int(np.ceil(length.max())) + 1
        t = np.linspace(0.0, 1.0, samples)
        pr = np.rint(rc[anchor, 0] + t[None, :] * delta[:, :1]).astype(np.int64)
        pc = np.rint(rc[anchor, 1] + t[None, :] * delta[:, 1:]).astype(np.int64)
        line_cost = length * factor[pr, pc].mean(axis=1, dtype=np.float64)
        ok = line_cost <= prefix[cand] - prefix[anchor] + 1e-9
        # The next cell is always reachable: it is the grid path's own step.
        best = cand[ok].max() if ok.any() else anchor + 1
        keep.append(int(best))
        anchor = int(best)
    return np.array(keep)
