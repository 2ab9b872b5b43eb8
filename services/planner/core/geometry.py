"""The geometry of a grid: cell <-> world conversions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InvalidInput


@dataclass(frozen=True, slots=True)
class GridGeometry:
    """Where a row-major grid sits: cell ``[row, col]`` covers
    ``x ∈ origin_x + col·res + [0, res)``, ``y ∈ origin_y + row·res + [0, res)``
    (the ROS OccupancyGrid convention, origin yaw 0)."""

    resolution_m: float
    origin_x_m: float
    origin_y_m: float
    rows: int
    cols: int

    def __post_init__(self) -> None:
        if not self.resolution_m > 0.0:
            raise InvalidInput(
                f"grid resolution must be > 0 m, got {self.resolution_m} m"
            )
        if self.rows < 1 or self.cols < 1:
            raise InvalidInput(
                f"grid must have at least one cell, got {self.rows}×{self.cols}"
            )

    @property
    def shape(self) -> tuple[int, int]:
        return (self.rows, self.cols)

    def world_to_cell(
        self, x_m: np.ndarray | float, y_m: np.ndarray | float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Row and column indices (int64, possibly outside the grid) of points."""
        col = np.floor((np.asarray(x_m) - self.origin_x_m) / self.resolution_m)
        row = np.floor((np.asarray(y_m) - self.origin_y_m) / self.resolution_m)
        return row.astype(np.int64), col.astype(np.int64)

    def cell_to_world(
        self, row: np.ndarray | int, col: np.ndarray | int
    ) -> tuple[np.ndarray, np.ndarray]:
        """World coordinates of cell centres."""
        x = self.origin_x_m + (np.asarray(col) + 0.5) * self.resolution_m
        y = self.origin_y_m + (np.asarray(row) + 0.5) * self.resolution_m
        return x, y

    def contains(self, row: np.ndarray, col: np.ndarray) -> np.ndarray:
        """True where ``[row, col]`` is inside the grid."""
        return (row >= 0) & (row < self.rows) & (col >= 0) & (col < self.cols)
