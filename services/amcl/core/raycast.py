"""Vectorised ray casting on the grid by sphere tracing the blocked-cell distance."""

from __future__ import annotations

import numpy as np

from .gridmap import LocalizationMap

_SQRT2 = float(np.sqrt(2.0))


def cast_rays(
    grid: LocalizationMap,
    x: np.ndarray,
    y: np.ndarray,
    yaw: np.ndarray,
    max_range_m: float,
    *,
    refine_steps: int = 6,
) -> np.ndarray:
    """Range (m) from each origin along each heading to the first blocked cell.

    Same contract as amcl's ``map_calc_range``: a ray stops in an occupied or
    unknown cell; leaving the map or passing ``max_range_m`` gives
    ``max_range_m``. Instead of Bresenham's cell-by-cell walk, every ray jumps
    by the distance to the nearest blocked cell less √2 cells (the most two
    cell centres can mislead, so a jump never crosses a blocked cell), at
    least half a cell; a hit is then bisected ``refine_steps`` times between
    the last free and the first blocked sample.

    Parameters
    ----------
    x, y, yaw : broadcastable arrays, ray origins (m) and headings (rad) in the
        map frame.
    max_range_m : longest range returned.

    Returns
    -------
    float64 array of the broadcast shape, metres.
    """
    xb, yb, ab = np.broadcast_arrays(x, y, yaw)
    shape = xb.shape
    u0, v0 = grid.to_grid(xb.ravel(), yb.ravel())
    a = grid.grid_yaw(ab.ravel())
    du, dv = np.cos(a), np.sin(a)
    rows, cols = grid.shape
    max_t = max_range_m / grid.resolution_m
    out = np.full(u0.size, max_t)
    t = np.zeros(u0.size)
    last = np.zeros(u0.size)
    active = np.arange(u0.size)
    hit_idx: list[np.ndarray] = []
    dist = grid.ray_dist_cells
    while active.size:
        ta = t[active]
        u = u0[active] + ta * du[active]
        v = v0[active] + ta * dv[active]
        col = np.floor(u).astype(np.intp)
        row = np.floor(v).astype(np.intp)
        gone = (ta > max_t) | (col < 0) | (col >= cols) | (row < 0) | (row >= rows)
        d = np.zeros(active.size, np.float32)
        inside = ~gone
        d[inside] = dist[row[inside], col[inside]]
        hit = inside & (d <= 0.0)
        hit_idx.append(active[hit])
        keep = inside & ~hit
        active = active[keep]
        step = np.maximum(d[keep] - _SQRT2, 0.5)
        last[active] = step
        t[active] += step
    hits = np.concatenate(hit_idx)
    if hits.size:
        hi = t[hits]
        lo = hi - last[hits]
        for _ in range(refine_steps):
            mid = 0.5 * (lo + hi)
            col = np.floor(u0[hits] + mid * du[hits]).astype(np.intp)
            row = np.floor(v0[hits] + mid * dv[hits]).astype(np.intp)
            blocked = (
                grid.blocked[np.clip(row, 0, rows - 1), np.clip(col, 0, cols - 1)]
                | (col < 0)
                | (col >= cols)
                | (row < 0)
                | (row >= rows)
            )
            hi = np.where(blocked, mid, hi)
            lo = np.where(blocked, lo, mid)
        out[hits] = np.minimum(hi, max_t)
    return (out * grid.resolution_m).reshape(shape)
