"""Submaps: local probability grids anchored to a keyframe, finished when full."""

from __future__ import annotations

import numpy as np

from services.slam.core.grid import GridUpdate, ProbabilityGrid
from services.slam.core.pose import transform_points
from services.slam.core.search import Precomputed, precompute


class Submap:
    """A grid in the frame of keyframe ``anchor``; keyframes are inserted at
    their pose relative to the anchor. Finished submaps are cropped and frozen."""

    def __init__(
        self,
        index: int,
        anchor: int,
        half_extent_m: float,
        resolution_m: float,
        update: GridUpdate,
    ) -> None:
        n = int(np.ceil(2.0 * half_extent_m / resolution_m))
        self.index = index
        self.anchor = anchor
        self.grid = ProbabilityGrid(
            (n, n),
            resolution_m,
            -0.5 * n * resolution_m,
            -0.5 * n * resolution_m,
            update,
        )
        self.keyframes: list[int] = []
        self._local_xy: list[np.ndarray] = []
        self.finished = False
        self.last_tried = -(10**9)
        self._precomputed: Precomputed | None = None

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
