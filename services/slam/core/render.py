"""Re-render a global occupancy grid from submaps placed at their optimised anchors.

Each submap is first *splatted*: its log-odds dropped into the map cells under
it at its anchor's pose (:func:`splat`). A finished submap whose anchor has
not moved splats the same cells again, so the caller may keep its splat from
one render to the next; :func:`render` sums the splats over the window they
cover, not over the whole canvas.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.slam.core.grid import GridUpdate, OccupancyGrid, to_occupancy


@dataclass(frozen=True, slots=True)
class Splat:
    """One submap's log-odds summed per map cell: ``rows``, ``cols`` (int32,
    unique cells inside the canvas) and their ``logodds`` (float64)."""

    rows: np.ndarray
    cols: np.ndarray
    logodds: np.ndarray


def splat(
    logodds: np.ndarray,
    grid_origin_xy: np.ndarray,
    grid_resolution_m: float,
    anchor: np.ndarray,
    shape: tuple[int, int],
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
    rows, cols = shape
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
    ok = (cx >= 0) & (cx < cols) & (cy >= 0) & (cy < rows)
    cells, where = np.unique(cy[ok] * cols + cx[ok], return_inverse=True)
    summed = np.bincount(where, weights=v[ok], minlength=cells.size)
    return Splat(
        rows=(cells // cols).astype(np.int32),
        cols=(cells % cols).astype(np.int32),
        logodds=summed,
    )


def render(
    splats: list[Splat],
    shape: tuple[int, int],
    resolution_m: float,
    origin_xy: np.ndarray,
    update: GridUpdate,
) -> OccupancyGrid:
    """Sum the submaps' splats into one map-frame grid of ``shape`` and export it.

    Submaps should not overlap in keyframes (each keyframe's evidence counted
    once); the sum is clamped to the update's bounds. Cells no splat reaches
    are unknown.
    """
    cells = np.full(shape, -1, dtype=np.int8)
    out = OccupancyGrid(
        cells=cells,
        resolution_m=float(resolution_m),
        origin_x_m=float(origin_xy[0]),
        origin_y_m=float(origin_xy[1]),
    )
    splats = [s for s in splats if s.rows.size]
    if not splats:
        return out
    rows = np.concatenate([s.rows for s in splats])
    cols = np.concatenate([s.cols for s in splats])
    r0, c0 = int(rows.min()), int(cols.min())
    h, w = int(rows.max()) - r0 + 1, int(cols.max()) - c0 + 1
    flat = (rows - r0).astype(np.int64) * w + (cols - c0)
    weights = np.concatenate([s.logodds for s in splats])
    acc = np.bincount(flat, weights=weights, minlength=h * w)
    seen = np.zeros(h * w, dtype=bool)
    seen[flat] = True
    logodds = np.clip(acc, update.min, update.max)
    logodds[seen & (logodds == 0.0)] = 1e-6
    logodds[~seen] = 0.0
    window = to_occupancy(logodds.reshape(h, w), resolution_m, origin_xy)
    cells[r0 : r0 + h, c0 : c0 + w] = window.cells
    return out
