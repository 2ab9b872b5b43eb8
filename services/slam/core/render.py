"""Re-render a global occupancy grid from submaps placed at their optimised anchors.

Each submap is first *splatted*: its log-odds dropped into the map cells under
it at its anchor's pose (:func:`splat`). A finished submap whose anchor has
not moved splats the same cells again, so the caller may keep its splat from
one render to the next; :func:`render` sums the splats over the window they
cover, not over the whole canvas.

The map covers the configured canvas and every cell a submap reaches beyond
it: a building larger than ``map_size`` cells is mapped whole, not cut at the
canvas edge, up to ``MAX_CELLS`` cells (what ``mecanav.mapfile`` reads back);
a map that would be larger keeps to the canvas.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.slam.core.grid import GridUpdate, MapGrid

MAX_CELLS = 8192 * 8192
# Splat cells further than this from the canvas origin are dropped (a pose
# gone astray must not make indices overflow).
_FAR_CELLS = 2**30


@dataclass(frozen=True, slots=True)
class Splat:
    """One submap's log-odds summed per map cell: ``rows``, ``cols`` (int32,
    unique cells counted from the canvas origin, negative or past the canvas
    where the submap reaches beyond it) and their ``logodds`` (float64)."""

    rows: np.ndarray
    cols: np.ndarray
    logodds: np.ndarray


def splat(
    logodds: np.ndarray,
    grid_origin_xy: np.ndarray,
    grid_resolution_m: float,
    anchor: np.ndarray,
    resolution_m: float,
    origin_xy: np.ndarray,
    supersample: int = 2,
) -> Splat:
    """A submap's local log-odds array placed in the map at ``anchor``.

    ``grid_origin_xy`` is where the local cell (0, 0) corner lies in the
    anchor's frame. Each local cell is split into ``supersample²`` sub-cells
    carrying an equal share of its log-odds and dropped into the map cell under
    it, so rotated submaps leave no holes.
    """
    r, c = np.nonzero(logodds)
    k = supersample
    sub = (np.arange(k) + 0.5) / k
    val = logodds[r, c].astype(np.float64) / (k * k)
    lx = grid_origin_xy[0] + (c[:, None, None] + sub[None, None, :]) * grid_resolution_m
    ly = grid_origin_xy[1] + (r[:, None, None] + sub[None, :, None]) * grid_resolution_m
    lx, ly = np.broadcast_arrays(lx, ly)
    cth, sth = np.cos(anchor[2]), np.sin(anchor[2])
    wx = anchor[0] + cth * lx - sth * ly
    wy = anchor[1] + sth * lx + cth * ly
    cx = np.floor((wx.reshape(-1) - origin_xy[0]) / resolution_m).astype(np.int64)
    cy = np.floor((wy.reshape(-1) - origin_xy[1]) / resolution_m).astype(np.int64)
    v = np.repeat(val, k * k)
    ok = (np.abs(cx) < _FAR_CELLS) & (np.abs(cy) < _FAR_CELLS)
    stride = 2 * _FAR_CELLS
    key = (cy[ok] + _FAR_CELLS) * stride + (cx[ok] + _FAR_CELLS)
    cells, where = np.unique(key, return_inverse=True)
    summed = np.bincount(where, weights=v[ok], minlength=cells.size)
    return Splat(
        rows=(cells // stride - _FAR_CELLS).astype(np.int32),
        cols=(cells % stride - _FAR_CELLS).astype(np.int32),
        logodds=summed,
    )


def render(
    splats: list[Splat],
    shape: tuple[int, int],
    resolution_m: float,
    origin_xy: np.ndarray,
    update: GridUpdate,
) -> MapGrid:
    """Sum the submaps' splats into one map-frame grid and export it: int8
    cells, -1 where no splat reaches, else 0..100.

    The grid is the canvas (``shape`` cells from ``origin_xy``) grown to every
    cell a splat reaches, unless that would exceed ``MAX_CELLS``. Submaps
    should not overlap in keyframes (each keyframe's evidence counted once);
    the sum is clamped to the update's bounds.
    """
    splats = [s for s in splats if s.rows.size]
    r0, c0, r1, c1 = 0, 0, shape[0], shape[1]
    for s in splats:
        r0, r1 = min(r0, int(s.rows.min())), max(r1, int(s.rows.max()) + 1)
        c0, c1 = min(c0, int(s.cols.min())), max(c1, int(s.cols.max()) + 1)
    clipped = (r1 - r0) * (c1 - c0) > MAX_CELLS
    if clipped:
        r0, c0, r1, c1 = 0, 0, shape[0], shape[1]
    h, w = r1 - r0, c1 - c0
    # Summed densely over the grid, one splat at a time: a large building's
    # splats together hold several times its cells.
    acc = np.zeros(h * w, dtype=np.float32)
    seen = np.zeros(h * w, dtype=bool)
    for s in splats:
        rows, cols, logodds = s.rows, s.cols, s.logodds
        if clipped:  # only then can a splat reach past the grid
            inside = (rows >= r0) & (rows < r1) & (cols >= c0) & (cols < c1)
            rows, cols, logodds = rows[inside], cols[inside], logodds[inside]
        flat = (rows - r0).astype(np.int64) * w + (cols - c0)
        acc[flat] += logodds
        seen[flat] = True
    cells = np.full(h * w, -1, dtype=np.int8)
    known = np.clip(acc[seen], update.min, update.max)
    cells[seen] = np.rint(100.0 / (1.0 + np.exp(-known))).astype(np.int8)
    return MapGrid(
        cells=cells.reshape(h, w),
        resolution_m=float(resolution_m),
        origin_x_m=float(origin_xy[0] + c0 * resolution_m),
        origin_y_m=float(origin_xy[1] + r0 * resolution_m),
    )
