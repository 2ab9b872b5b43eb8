"""Coarse graphs over blocks of a fine grid, to find a corridor for the fine search.

Two graphs over ``k × k`` blocks:

- ``block_path``: one node per block with any traversable cell; neighbouring
  blocks connect where traversable fine cells touch across their border. Fast,
  but a block whose traversable cells are split (a wall corner inside it) can
  pass a path that the fine grid cannot follow.
- ``component_path``: one node per connected piece of traversable cells inside a
  block (HPA*'s clusters, Botea, Müller & Schaeffer 2004), joined where fine
  cells of two pieces touch. Every coarse path then has a fine path through the
  same blocks, and every fine path a coarse one: sound and complete.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from .search import _MOVES, GridGraph, cheapest, octile
from .traversal import CostFactor


def block_path(
    factor: CostFactor,
    s_cell,
    g_cell,
    k: int,
    step_m: float,
    algorithm: str,
    blocked_factor: float,
) -> np.ndarray | None:
    """Blocks (n, 2) of the coarse path over whole blocks, or None.

    ``factor`` is the per-cell cost factor, ∞ where not traversable. A block's
    cost is the mean factor over every other row and column of it, untraversable
    cells counting ``blocked_factor``; only the border cells are read in full.
    """
    f = factor.padded(k)
    rb, cb = f.shape[0] // k, f.shape[1] // k
    stride = 2 if k % 2 == 0 else 1
    half = k // stride
    sub = np.minimum(f[::stride, ::stride], blocked_factor)
    mean_factor = sub.reshape(rb, half, cb, half).mean(axis=3).mean(axis=1)
    left, right = np.isfinite(f[:, k - 1 : -1 : k]), np.isfinite(f[:, k::k])
    top, bottom = np.isfinite(f[k - 1 : -1 : k, :]), np.isfinite(f[k::k, :])
    east = np.zeros((rb, cb), dtype=bool)
    east[:, :-1] = (left & right).reshape(rb, k, cb - 1).any(1)
    south = np.zeros((rb, cb), dtype=bool)
    south[:-1, :] = (top & bottom).reshape(rb - 1, cb, k).any(2)
    se = np.zeros((rb, cb), dtype=bool)
    se[:-1, :-1] = left[k - 1 :: k][: rb - 1] & right[k::k]
    sw = np.zeros((rb, cb), dtype=bool)
    sw[:-1, 1:] = top[:, k:-1:k] & bottom[:, k - 1 : -1 : k]
    edge_ok = [_crossing(dr, dc, east, south, se, sw) for dr, dc in _MOVES]
    # A block takes part if some crossing leaves it, or it holds an end.
    nodes = np.zeros((rb, cb), dtype=bool)
    for ok in edge_ok:
        nodes |= ok
    nodes[s_cell[0] // k, s_cell[1] // k] = True
    nodes[g_cell[0] // k, g_cell[1] // k] = True
    graph = GridGraph(nodes, mean_factor, step_m * k, edge_ok)
    path = graph.shortest_path(
        graph.node(s_cell[0] // k, s_cell[1] // k),
        graph.node(g_cell[0] // k, g_cell[1] // k),
        algorithm,
    )
    return None if path is None else path.cells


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


def component_path(
    factor: CostFactor, s_cell, g_cell, k: int, step_m: float, algorithm: str
) -> np.ndarray | None:
    """Blocks (n, 2) of the coarse path over pieces of blocks, or None."""
    f = factor.padded(k)[:, :]
    p = np.isfinite(f)
    rows, cols = p.shape
    rb, cb = rows // k, cols // k
    # Label within blocks only: the structure joins cells of one (k, k) tile.
    structure = np.zeros((3, 3, 3, 3), dtype=bool)
    structure[1, 1] = True
    tiles = p.reshape(rb, k, cb, k).swapaxes(1, 2)
    labels4, n = ndimage.label(tiles, structure=structure)
    if n == 0:
        return None
    labels = labels4.swapaxes(1, 2).reshape(rows, cols)
    # Labels run block by block, so each block owns a contiguous label range.
    last = np.maximum.accumulate(labels4.reshape(rb * cb, k * k).max(axis=1))
    block_of = np.searchsorted(last, np.arange(1, n + 1))
    b_row, b_col = block_of // cb, block_of % cb
    size = np.bincount(labels.ravel(), minlength=n + 1)[1:]
    total = np.bincount(labels.ravel(), weights=np.where(p, f, 0.0).ravel())[1:]
    mean_factor = total / np.maximum(size, 1)

    # Cell pairs across vertical borders (run along axis 0), then horizontal
    # ones (run along axis 1); E/SE/NE and S/SE/SW moves.
    a_v, b_v = labels[:, k - 1 : -1 : k], labels[:, k::k]
    a_h, b_h = labels[k - 1 : -1 : k, :], labels[k::k, :]
    pairs = [
        (a_v, b_v, 0),
        (a_v[:-1], b_v[1:], 0),
        (a_v[1:], b_v[:-1], 0),
        (a_h, b_h, 1),
        (a_h[:, :-1], b_h[:, 1:], 1),
        (a_h[:, 1:], b_h[:, :-1], 1),
    ]
    codes = []
    for a, b, run_axis in pairs:
        code = np.where((a > 0) & (b > 0), a.astype(np.int64) * (n + 1) + b, 0)
        # Neighbouring pairs along a border mostly join the same two pieces.
        fresh = code != np.roll(code, 1, axis=run_axis)
        codes.append(code[fresh & (code > 0)])
    code = np.unique(np.concatenate(codes))
    tail, head = code // (n + 1) - 1, code % (n + 1) - 1
    tail, head = np.concatenate((tail, head)), np.concatenate((head, tail))
    order = np.argsort(tail, kind="stable")
    tail, head = tail[order], head[order]
    hop = np.hypot(b_row[tail] - b_row[head], b_col[tail] - b_col[head])
    weight = hop * step_m * k * 0.5 * (mean_factor[tail] + mean_factor[head])
    indptr = np.zeros(n + 1, dtype=np.int32)
    np.cumsum(np.bincount(tail, minlength=n), out=indptr[1:])
    start = int(labels[s_cell]) - 1
    goal = int(labels[g_cell]) - 1
    h = None
    if algorithm == "astar":
        h = octile(b_row, b_col, b_row[goal], b_col[goal], step_m * k)
    found = cheapest(
        indptr, head.astype(np.int32), weight, tail, h, start, goal, step_m * k
    )
    if found is None:
        return None
    ids, _ = found
    return np.column_stack((b_row[ids], b_col[ids]))


def corridor_mask(blocks: np.ndarray, radius: int, k: int, shape) -> np.ndarray:
    """Fine cells of the coarse path's blocks dilated by ``radius`` blocks."""
    rows, cols = shape
    rb, cb = -(-rows // k), -(-cols // k)
    coarse = np.zeros((rb, cb), dtype=bool)
    coarse[blocks[:, 0], blocks[:, 1]] = True
    if radius > 0:
        coarse = ndimage.binary_dilation(
            coarse, structure=np.ones((3, 3), dtype=bool), iterations=radius
        )
    return np.repeat(np.repeat(coarse, k, axis=0), k, axis=1)[:rows, :cols]
