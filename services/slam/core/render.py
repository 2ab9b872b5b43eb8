"""Re-render a global occupancy grid from keyframe scans at their optimised poses."""

from __future__ import annotations

import numpy as np

from services.slam.core.grid import GridUpdate, OccupancyGrid, to_occupancy


def render(
    keyframe_points: list[np.ndarray],
    poses: np.ndarray,
    sensor_xy: np.ndarray,
    shape: tuple[int, int],
    resolution_m: float,
    origin_xy: np.ndarray,
    update: GridUpdate,
    batch: int = 64,
) -> OccupancyGrid:
    """Sum every keyframe's hits and misses into one log-odds grid.

    Counts are accumulated with ``bincount`` over batches of keyframes and
    turned into log-odds once, clamped to the update's bounds; cells outside
    the grid are dropped. ``keyframe_points[i]`` are base-frame endpoints of
    keyframe ``i`` and ``poses[i]`` its map-frame pose.
    """
    rows, cols = shape
    n_cells = rows * cols
    hits = np.zeros(n_cells, dtype=np.float64)
    misses = np.zeros(n_cells, dtype=np.float64)
    step = resolution_m
    for b0 in range(0, len(keyframe_points), batch):
        pts = keyframe_points[b0 : b0 + batch]
        if not pts:
            continue
        counts = np.array([len(p) for p in pts])
        owner = np.repeat(np.arange(len(pts)), counts)
        local = np.concatenate(pts).astype(np.float64)
        pose = poses[b0 : b0 + len(pts)][owner]
        c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        ex = pose[:, 0] + c * local[:, 0] - s * local[:, 1]
        ey = pose[:, 1] + s * local[:, 0] + c * local[:, 1]
        ox = pose[:, 0] + c * sensor_xy[0] - s * sensor_xy[1]
        oy = pose[:, 1] + s * sensor_xy[0] + c * sensor_xy[1]
        _accumulate(hits, ex, ey, origin_xy, resolution_m, rows, cols)
        length = np.hypot(ex - ox, ey - oy)
        # One sample per cell along the ray, stopping a cell short of the hit.
        n = np.maximum(np.ceil((length - resolution_m) / step), 0).astype(np.int64)
        ray = np.repeat(np.arange(len(n)), n)
        start = np.cumsum(n) - n
        t = (np.arange(int(n.sum())) - start[ray]) * step / np.maximum(length[ray], 1e-9)
        sx = ox[ray] + t * (ex - ox)[ray]
        sy = oy[ray] + t * (ey - oy)[ray]
        _accumulate(misses, sx, sy, origin_xy, resolution_m, rows, cols)
    logodds = np.clip(hits * update.hit + misses * update.miss, update.min, update.max)
    seen = (hits + misses) > 0
    logodds[seen & (logodds == 0.0)] = 1e-6
    logodds[~seen] = 0.0
    return to_occupancy(logodds.reshape(rows, cols), resolution_m, origin_xy)


def _accumulate(acc, x, y, origin_xy, res, rows, cols) -> None:
    cx = np.floor((x - origin_xy[0]) / res).astype(np.int64)
    cy = np.floor((y - origin_xy[1]) / res).astype(np.int64)
    ok = (cx >= 0) & (cx < cols) & (cy >= 0) & (cy < rows)
    acc += np.bincount(cy[ok] * cols + cx[ok], minlength=rows * cols)
