"""Cost values, the Costmap container, the static layer and display downsampling.

Cost semantics are costmap_2d's (``cost_values.h``): 0 free, 1..252 inflated
cost decaying away from obstacles, 253 inscribed (the footprint's inscribed
circle would touch an obstacle), 254 lethal, 255 unknown.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InvalidInput
from .geometry import GridGeometry

FREE_SPACE = 0
MAX_NON_OBSTACLE = 252
INSCRIBED = 253
LETHAL = 254
NO_INFORMATION = 255


@dataclass(frozen=True, slots=True)
class Costmap:
    """A read-only uint8 cost grid and where it sits in its frame."""

    cost: np.ndarray
    geometry: GridGeometry

    def __post_init__(self) -> None:
        if self.cost.dtype != np.uint8 or self.cost.shape != self.geometry.shape:
            raise InvalidInput(
                f"costmap needs a uint8 array of shape {self.geometry.shape}, "
                f"got {self.cost.dtype} {self.cost.shape}"
            )

    def cost_at(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """Cost at world points; points outside the grid read as unknown."""
        geo = self.geometry
        inv = 1.0 / geo.resolution_m
        col = (np.asarray(x_m, dtype=np.float64) - geo.origin_x_m) * inv
        row = (np.asarray(y_m, dtype=np.float64) - geo.origin_y_m) * inv
        inside = (col >= 0.0) & (col < geo.cols) & (row >= 0.0) & (row < geo.rows)
        # Truncation is floor for the non-negative coordinates kept.
        flat = row.astype(np.int32) * geo.cols + col.astype(np.int32)
        out = np.full(np.shape(flat), NO_INFORMATION, dtype=np.uint8)
        out[inside] = self.cost.ravel()[flat[inside]]
        return out


def frozen_copy(array: np.ndarray) -> np.ndarray:
    """A copy the caller cannot change under us and we cannot change under them."""
    out = np.array(array, copy=True)
    out.setflags(write=False)
    return out


def static_layer(occupancy: np.ndarray, occupied_threshold: int) -> np.ndarray:
    """Costs of a map: unknown (-1) → 255, ≥ threshold → 254, else free.

    Parameters
    ----------
    occupancy : int8 array (rows, cols), -1 unknown or 0..100 occupancy percent.
    occupied_threshold : percent at or above which a cell is an obstacle.
    """
    occ = np.asarray(occupancy)
    if occ.ndim != 2:
        raise InvalidInput(f"occupancy grid must be 2-D, got shape {occ.shape}")
    cost = np.zeros(occ.shape, dtype=np.uint8)
    cost[occ >= occupied_threshold] = LETHAL
    cost[occ < 0] = NO_INFORMATION
    return cost


def downsample(costmap: Costmap, factor: int) -> Costmap:
    """A coarser copy for display: each block keeps its worst known cost.

    A block reads unknown only when all its cells are unknown; edge blocks that
    the factor does not divide are padded with unknown.
    """
    if factor < 1:
        raise InvalidInput(f"downsample factor must be ≥ 1, got {factor}")
    geo = costmap.geometry
    rows = -(-geo.rows // factor)
    cols = -(-geo.cols // factor)
    padded = np.full((rows * factor, cols * factor), NO_INFORMATION, dtype=np.uint8)
    padded[: geo.rows, : geo.cols] = costmap.cost
    blocks = (
        padded.reshape(rows, factor, cols, factor)
        .swapaxes(1, 2)
        .reshape(rows, cols, factor * factor)
    )
    known = np.where(blocks == NO_INFORMATION, 0, blocks.astype(np.int16) + 1)
    worst = known.max(axis=2)
    out = np.where(worst == 0, NO_INFORMATION, worst - 1).astype(np.uint8)
    out.setflags(write=False)
    return Costmap(
        cost=out,
        geometry=GridGeometry(
            resolution_m=geo.resolution_m * factor,
            origin_x_m=geo.origin_x_m,
            origin_y_m=geo.origin_y_m,
            rows=rows,
            cols=cols,
        ),
    )


def to_occupancy(cost: np.ndarray) -> np.ndarray:
    """Costs as int8 occupancy for display, costmap_2d_publisher's translation:
    0 → 0, 1..252 → 1..98, 253 → 99, 254 → 100, 255 → -1."""
    table = np.zeros(256, dtype=np.int8)
    table[1:253] = 1 + (97 * (np.arange(1, 253) - 1)) // 251
    table[INSCRIBED] = 99
    table[LETHAL] = 100
    table[NO_INFORMATION] = -1
    return table[cost]
