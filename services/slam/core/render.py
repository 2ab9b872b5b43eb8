"""Re-render a global occupancy grid from submaps placed at their optimised anchors."""

from __future__ import annotations

import numpy as np

from services.slam.core.grid import GridUpdate, OccupancyGrid, to_occupancy


def render(
    grids: list[tuple[np.ndarray, np.ndarray, float, np.ndarray]],
    shape: tuple[int, int],
    resolution_m: float,
    origin_xy: np.ndarray,
    update: GridUpdate,
    supersample: int = 2,
) -> OccupancyGrid:
    """Sum submap log-odds into one map-frame grid and export it.

    ``grids`` holds ``(logodds, grid_origin_xy, grid_resolution_m, anchor_pose)``
    per submap: a local log-odds array, where its cell (0, 0) corner lies in the
    anchor's frame, and the anchor's map-frame pose. Each local cell is split
    into ``supersample²`` sub-cells carrying an equal share of its log-odds and
    dropped into the map cell under it, so rotated submaps leave no holes.
    Submaps should not overlap in keyframes (each keyframe's evidence counted
    once); the sum is clamped to the update's bounds.
    """
    rows, cols = shape
    acc = np.zeros(rows * cols, dtype=np.float64)
    seen = np.zeros(rows * cols, dtype=bool)
    k = supersample
    sub = (np.arange(k) + 0.5) / k
    for logodds, g_origin, g_res, anchor in grids:
        r, c = np.nonzero(logodds)
        if len(r) == 0:
            continue
        val = logodds[r, c].astype(np.float64) / (k * k)
        lx = g_origin[0] + (c[:, None, None] + sub[None, None, :]) * g_res
        ly = g_origin[1] + (r[:, None, None] + sub[None, :, None]) * g_res
        lx, ly = np.broadcast_arrays(lx, ly)
        cth, sth = np.cos(anchor[2]), np.sin(anchor[2])
        wx = anchor[0] + cth * lx - sth * ly
        wy = anchor[1] + sth * lx + cth * ly
        cx = np.floor((wx.reshape(-1) - origin_xy[0]) / resolution_m).astype(np.int64)
        cy = np.floor((wy.reshape(-1) - origin_xy[1]) / resolution_m).astype(np.int64)
        v = np.repeat(val, k * k)
        ok = (cx >= 0) & (cx < cols) & (cy >= 0) & (cy < rows)
        flat = cy[ok] * cols + cx[ok]
        acc += np.bincount(flat, weights=v[ok], minlength=rows * cols)
        seen[flat] = True
    logodds = np.clip(acc, update.min, update.max)
    logodds[seen & (logodds == 0.0)] = 1e-6
    logodds[~seen] = 0.0
    return to_occupancy(logodds.reshape(rows, cols), resolution_m, origin_xy)
