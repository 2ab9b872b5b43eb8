"""Submaps: local probability grids anchored to a keyframe, finished when full."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mecanav.se2 import transform_points
from services.slam.core.grid import GridUpdate, ProbabilityGrid
from services.slam.core.search import Precomputed, precompute


@dataclass(frozen=True, slots=True)
class SubmapState:
    """A submap as arrays: its grid (``logodds``, ``prob``, ``origin_xy``, the
    ``known_min`` / ``known_max`` cell window), its keyframes (K,) and their
    positions ``local_xy`` (K, 2) in the submap's frame."""

    index: int
    anchor: int
    keyframes: np.ndarray
    local_xy: np.ndarray
    finished: bool
    last_tried: int
    logodds: np.ndarray
    prob: np.ndarray
    origin_xy: np.ndarray
    known_min: np.ndarray
    known_max: np.ndarray


class Submap:
    """A grid in the frame of keyframe ``anchor``; keyframes are inserted at
    their pose relative to the anchor. Finished submaps are cropped and frozen."""

    def __init__(self, index: int, anchor: int, grid: ProbabilityGrid) -> None:
        self.index = index
        self.anchor = anchor
        self.grid = grid
        self.keyframes: list[int] = []
        self._local_xy: list[np.ndarray] = []
        self.finished = False
        self.last_tried = -(10**9)
        self._precomputed: Precomputed | None = None

    @staticmethod
    def empty(
        index: int,
        anchor: int,
        half_extent_m: float,
        resolution_m: float,
        update: GridUpdate,
    ) -> Submap:
        """A new submap: a square grid of ``±half_extent_m`` around its anchor."""
        n = int(np.ceil(2.0 * half_extent_m / resolution_m))
        half = -0.5 * n * resolution_m
        return Submap(
            index, anchor, ProbabilityGrid((n, n), resolution_m, half, half, update)
        )

    def insert(
        self,
        keyframe: int,
        local_pose: np.ndarray,
        points: np.ndarray,
        sensor_xy: np.ndarray,
    ) -> None:
        """Insert a keyframe's points (base frame) at ``local_pose`` in this submap."""
        world = transform_points(local_pose, points)
        origin = transform_points(local_pose, sensor_xy[None, :])[0]
        self.grid.insert(origin, world)
        self.keyframes.append(keyframe)
        self._local_xy.append(np.asarray(local_pose[:2], dtype=np.float64))

    def finish(self) -> None:
        """Freeze: trim the grid to its observed cells."""
        self.grid = self.grid.cropped()
        self.finished = True
        self._centroid = np.mean(self._local_xy, axis=0)

    def centroid_local(self) -> np.ndarray:
        """Mean keyframe position in the submap's frame, m."""
        if self.finished:
            return self._centroid
        return np.mean(self._local_xy, axis=0)

    def precomputed(self, depth: int, margin_cells: int) -> Precomputed:
        """The branch-and-bound stack, built on first use."""
        if self._precomputed is None or len(self._precomputed.levels) != depth + 1:
            self._precomputed = precompute(self.grid, depth, margin_cells)
        return self._precomputed

    def drop_precomputed(self) -> None:
        self._precomputed = None

    def state(self) -> SubmapState:
        """A copy of the submap as arrays (the search stack is not kept)."""
        g = self.grid
        return SubmapState(
            index=self.index,
            anchor=self.anchor,
            keyframes=np.array(self.keyframes, dtype=np.int64),
            local_xy=np.array(self._local_xy, dtype=np.float64).reshape(-1, 2),
            finished=self.finished,
            last_tried=self.last_tried,
            logodds=g.logodds.copy(),
            prob=g.prob.copy(),
            origin_xy=g.origin.copy(),
            known_min=g.known_min.copy(),
            known_max=g.known_max.copy(),
        )

    @staticmethod
    def restore(state: SubmapState, resolution_m: float, update: GridUpdate) -> Submap:
        """The submap :meth:`state` described."""
        grid = ProbabilityGrid.from_arrays(
            state.logodds,
            state.prob,
            resolution_m,
            state.origin_xy,
            update,
            state.known_min,
            state.known_max,
        )
        submap = Submap(int(state.index), int(state.anchor), grid)
        submap.keyframes = [int(k) for k in state.keyframes]
        submap._local_xy = [np.array(xy, dtype=np.float64) for xy in state.local_xy]
        submap.finished = bool(state.finished)
        submap.last_tried = int(state.last_tried)
        if submap.finished:
            submap._centroid = np.mean(submap._local_xy, axis=0)
        return submap
