"""How well the saved map matches the world, cell by cell, in the world's grid."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mecanav.mapfile import GridMap

from .frames import MapFrame

FREE, OCCUPIED, UNKNOWN = 0, 1, 2
# Occupancy (0..100) classes: the explorer's free threshold and map_server's
# occupied one.
FREE_BELOW = 25
OCCUPIED_FROM = 65


@dataclass(frozen=True)
class MapScore:
    """Agreement over the reachable cells; ``built`` is the saved map's class per
    world cell (for pictures), ``reachable`` the cells that were scored."""

    agreement: float
    free_agreement: float
    occupied_agreement: float
    cells: int
    built: np.ndarray
    truth: np.ndarray
    reachable: np.ndarray


def classes(cells: np.ndarray) -> np.ndarray:
    """Occupancy values → FREE / OCCUPIED / UNKNOWN."""
    out = np.full(cells.shape, UNKNOWN, np.int8)
    out[(cells >= 0) & (cells < FREE_BELOW)] = FREE
    out[cells >= OCCUPIED_FROM] = OCCUPIED
    return out


def reachable_free(free: np.ndarray, start_rc: tuple[int, int]) -> np.ndarray:
    """Free cells 4-connected to ``start_rc`` (grown one ring at a time)."""
    reach = np.zeros_like(free)
    reach[start_rc] = free[start_rc]
    while True:
        grown = reach.copy()
        grown[1:, :] |= reach[:-1, :]
        grown[:-1, :] |= reach[1:, :]
        grown[:, 1:] |= reach[:, :-1]
        grown[:, :-1] |= reach[:, 1:]
        grown &= free
        if (grown == reach).all():
            return reach
        reach = grown


def _dilate(mask: np.ndarray) -> np.ndarray:
    """Cells with a True cell among their 8 neighbours or themselves."""
    padded = np.pad(mask, 1)
    rows, cols = mask.shape
    out = np.zeros_like(mask)
    for dr in (0, 1, 2):
        for dc in (0, 1, 2):
            out |= padded[dr : dr + rows, dc : dc + cols]
    return out


def built_in_world_grid(truth: GridMap, built: GridMap, frame: MapFrame) -> np.ndarray:
    """The saved map's class at each world cell's centre (UNKNOWN off the map)."""
    rows, cols = truth.cells.shape
    res = truth.resolution_m
    o = truth.origin
    cx = o.x + (np.arange(cols) + 0.5) * res
    cy = o.y + (np.arange(rows) + 0.5) * res
    wx, wy = np.meshgrid(cx, cy)
    s = frame.start
    c, si = math.cos(s.yaw), math.sin(s.yaw)
    mx = c * (wx - s.x) + si * (wy - s.y)
    my = -si * (wx - s.x) + c * (wy - s.y)
    bo = built.origin
    bc, bs = math.cos(bo.yaw), math.sin(bo.yaw)
    gx = bc * (mx - bo.x) + bs * (my - bo.y)
    gy = -bs * (mx - bo.x) + bc * (my - bo.y)
    ix = np.floor(gx / built.resolution_m).astype(np.intp)
    iy = np.floor(gy / built.resolution_m).astype(np.intp)
    brows, bcols = built.cells.shape
    inside = (ix >= 0) & (ix < bcols) & (iy >= 0) & (iy < brows)
    out = np.full((rows, cols), UNKNOWN, np.int8)
    out[inside] = classes(built.cells)[iy[inside], ix[inside]]
    return out


def score_map(truth: GridMap, built: GridMap, frame: MapFrame) -> MapScore:
    """Agreement of ``built`` (SLAM's frame) with ``truth`` (the world's grid).

    Scored cells: the free cells reachable from the start, and the occupied
    cells bordering them (the walls the robot can see). A free cell agrees
    when the built map says free there; an occupied one when the built map
    has an occupied cell within one cell of it (a wall's edge may fall either
    side of a cell boundary).
    """
    true_class = classes(truth.cells)
    res, o = truth.resolution_m, truth.origin
    start_rc = (
        math.floor((frame.start.y - o.y) / res),
        math.floor((frame.start.x - o.x) / res),
    )
    free = reachable_free(true_class == FREE, start_rc)
    walls = (true_class == OCCUPIED) & _dilate(free)
    built_class = built_in_world_grid(truth, built, frame)
    free_ok = free & (built_class == FREE)
    wall_ok = walls & _dilate(built_class == OCCUPIED)
    n_free, n_walls = int(free.sum()), int(walls.sum())
    total = n_free + n_walls
    return MapScore(
        agreement=(int(free_ok.sum()) + int(wall_ok.sum())) / max(total, 1),
        free_agreement=int(free_ok.sum()) / max(n_free, 1),
        occupied_agreement=int(wall_ok.sum()) / max(n_walls, 1),
        cells=total,
        built=built_class,
        truth=true_class,
        reachable=free | walls,
    )
