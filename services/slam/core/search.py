"""Branch-and-bound correlative search of a scan over a wide window of a submap.

Olson's multi-resolution correlative matching as Cartographer runs it (Hess et
al., "Real-time loop closure in 2D LIDAR SLAM", ICRA 2016, §V): level ``h`` of a
precomputed stack holds, at each cell, the maximum probability over the
``2^h × 2^h`` cells above and to the right of it, so the score of a candidate
offset at level ``h`` bounds every finer offset it covers. A greedy dive down
the best branches finds a first complete score; then each level's nodes whose
bound beats the best score so far (at first the acceptance threshold) are
expanded together, in one array operation per level rather than one call per
node.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from services.slam.core.grid import ProbabilityGrid
from services.slam.core.matcher import Match

# Nodes scored in one array operation, and the most a level keeps.
FRONTIER_CHUNK = 16_384
MAX_FRONTIER = 65_536


@dataclass(frozen=True, slots=True)
class Precomputed:
    """Max-pooled probability stack of one grid, as uint8 (255 = certain hit)."""

    levels: list[np.ndarray]
    pad: int
    origin: np.ndarray
    resolution_m: float


def precompute(grid: ProbabilityGrid, depth: int, margin_cells: int) -> Precomputed:
    """Build levels ``0..depth``, padded so that a point inside the grid stays
    inside the stack for any offset up to ``margin_cells``; the padding reads
    as never observed."""
    pad = 2**depth + margin_cells
    prob = grid.prob
    base = np.full(
        (prob.shape[0] + 2 * pad, prob.shape[1] + 2 * pad),
        grid.update.unknown_prob,
        dtype=np.float32,
    )
    base[pad:-pad, pad:-pad] = prob
    level = np.rint(base * 255.0).astype(np.uint8)
    levels = [level]
    for h in range(1, depth + 1):
        s = 2 ** (h - 1)
        nxt = level.copy()
        np.maximum(nxt[:-s, :], level[s:, :], out=nxt[:-s, :])
        tmp = nxt.copy()
        np.maximum(tmp[:, :-s], nxt[:, s:], out=tmp[:, :-s])
        level = tmp
        levels.append(level)
    return Precomputed(
        levels=levels,
        pad=pad,
        origin=grid.origin.copy(),
        resolution_m=grid.resolution_m,
    )


def depth_for_window(window_cells: int) -> int:
    """Stack depth whose coarsest step is about half the window's width."""
    return max(0, math.ceil(math.log2(2 * window_cells + 1)) - 2)


class _Search:
    """One search: rotated point cells per angle and a best-so-far."""

    def __init__(
        self,
        pre: Precomputed,
        points: np.ndarray,
        center: np.ndarray,
        window_cells: int,
        angles: np.ndarray,
        min_score: float,
    ) -> None:
        self.pre = pre
        self.window = window_cells
        self.angles = angles
        c = np.cos(angles)[:, None]
        s = np.sin(angles)[:, None]
        wx = c * points[:, 0] - s * points[:, 1] + center[0]
        wy = s * points[:, 0] + c * points[:, 1] + center[1]
        res = pre.resolution_m
        col = np.floor((wx - pre.origin[0]) / res).astype(np.int64) + pre.pad
        row = np.floor((wy - pre.origin[1]) / res).astype(np.int64) + pre.pad
        rows, cols = pre.levels[0].shape
        # Offsets run over [-w, w + 2^depth): points that stay inside the stack
        # for all of them are looked up, the few others read as never observed.
        lo = window_cells
        hi_r = rows - window_cells - 2 ** (len(pre.levels) - 1)
        hi_c = cols - window_cells - 2 ** (len(pre.levels) - 1)
        self.valid = (row >= lo) & (row < hi_r) & (col >= lo) & (col < hi_c)
        self.base = np.where(self.valid, row * cols + col, 0)
        self.cols = cols
        self.unknown = int(pre.levels[0][0, 0])
        self.n = points.shape[0]
        self.best_score = min_score * 255.0 * self.n
        self.best: tuple[int, int, int] | None = None

    def evaluate(self, level: int, k: np.ndarray, dx: np.ndarray, dy: np.ndarray):
        flat = self.pre.levels[level].reshape(-1)
        vals = flat[self.base[k] + (dy * self.cols + dx)[:, None]]
        return np.where(self.valid[k], vals, self.unknown).sum(axis=1, dtype=np.int64)

    def children(self, level: int, k, dx, dy):
        """The up to four nodes of ``level - 1`` under each node of ``level``."""
        half = 2 ** (level - 1)
        cdx = (dx[:, None] + np.array([0, half, 0, half])).reshape(-1)
        cdy = (dy[:, None] + np.array([0, 0, half, half])).reshape(-1)
        ck = np.repeat(k, 4)
        keep = (cdx <= self.window) & (cdy <= self.window)
        return ck[keep], cdx[keep], cdy[keep]

    def scores(self, level: int, k, dx, dy) -> np.ndarray:
        """:meth:`evaluate` in chunks, so a wide frontier stays small in memory."""
        out = np.empty(len(k), dtype=np.int64)
        for a in range(0, len(k), FRONTIER_CHUNK):
            b = a + FRONTIER_CHUNK
            out[a:b] = self.evaluate(level, k[a:b], dx[a:b], dy[a:b])
        return out

    def dive(self, level: int, k, dx, dy, bounds) -> None:
        """Follow the best child from the best node down to one offset: a
        good score early lets :meth:`sweep` cut most of the tree."""
        i = int(np.argmax(bounds))
        k, dx, dy, b = k[i : i + 1], dx[i : i + 1], dy[i : i + 1], bounds[i : i + 1]
        i = 0
        for lv in range(level, 0, -1):
            k, dx, dy = self.children(lv, k, dx, dy)
            b = self.scores(lv - 1, k, dx, dy)
            i = int(np.argmax(b))
            k, dx, dy = k[i : i + 1], dx[i : i + 1], dy[i : i + 1]
        if b[i] > self.best_score:
            self.best_score = float(b[i])
            self.best = (int(k[0]), int(dx[0]), int(dy[0]))

    def sweep(self, level: int, k, dx, dy, bounds) -> None:
        """Level by level, expand every node whose bound beats the best score
        so far, all of a level in one array operation; keep the best offset.
        A frontier over ``MAX_FRONTIER`` nodes keeps its best bounds."""
        while True:
            keep = bounds > self.best_score
            k, dx, dy, bounds = k[keep], dx[keep], dy[keep], bounds[keep]
            if len(k) == 0:
                return
            if level == 0:
                i = int(np.argmax(bounds))
                self.best_score = float(bounds[i])
                self.best = (int(k[i]), int(dx[i]), int(dy[i]))
                return
            if len(k) > MAX_FRONTIER:
                top = np.argpartition(-bounds, MAX_FRONTIER)[:MAX_FRONTIER]
                k, dx, dy = k[top], dx[top], dy[top]
            k, dx, dy = self.children(level, k, dx, dy)
            level -= 1
            bounds = self.scores(level, k, dx, dy)


def branch_and_bound(
    pre: Precomputed,
    points: np.ndarray,
    center: np.ndarray,
    window_m: float,
    window_rad: float,
    angle_step_rad: float,
    min_score: float,
    depth: int | None = None,
) -> Match | None:
    """Best pose within the window whose mean probability beats ``min_score``.

    ``points`` are (N, 2) in the scan's frame, ``center`` the (x, y, yaw) guess
    in the grid's frame; ``depth`` (at most the stack's) defaults to
    :func:`depth_for_window`. Returns None when nothing in the window scores
    enough.
    """
    if len(points) == 0:
        return None
    w = int(round(window_m / pre.resolution_m))
    if depth is None:
        depth = depth_for_window(w)
    depth = min(depth, len(pre.levels) - 1)
    n_ang = int(round(window_rad / angle_step_rad))
    angles = center[2] + np.arange(-n_ang, n_ang + 1) * angle_step_rad
    search = _Search(pre, points, center, w, angles, min_score)
    top = np.arange(-w, w + 1, 2**depth)
    kk, yy, xx = np.meshgrid(np.arange(len(angles)), top, top, indexing="ij")
    k, dx, dy = kk.reshape(-1), xx.reshape(-1), yy.reshape(-1)
    bounds = search.scores(depth, k, dx, dy)
    search.dive(depth, k, dx, dy, bounds)
    search.sweep(depth, k, dx, dy, bounds)
    if search.best is None:
        return None
    bk, bdx, bdy = search.best
    res = pre.resolution_m
    pose = np.array([center[0] + bdx * res, center[1] + bdy * res, angles[bk]])
    return Match(pose=pose, score=search.best_score / (255.0 * len(points)))
