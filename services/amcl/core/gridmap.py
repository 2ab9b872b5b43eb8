"""The map as AMCL needs it: free space, a distance field, and world↔cell lookups."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from scipy import ndimage

from mecanav.se2 import Pose2

from .errors import MapError

if TYPE_CHECKING:
    from services.amcl.config import AmclConfig


@dataclass(frozen=True, eq=False)
class LocalizationMap:
    """An occupancy grid prepared for localization.

    Built by :func:`build_grid`. Cell ``(row, col)`` covers
    ``[col·res, (col+1)·res) × [row·res, (row+1)·res)`` in the grid frame,
    whose origin is ``origin`` in the map frame (the ROS OccupancyGrid
    convention: row 0 is the lowest y).

    Attributes
    ----------
    resolution_m : metres per cell.
    origin : pose of cell (0, 0)'s corner in the map frame.
    free : bool (rows×cols), cells a robot may stand in.
    blocked : bool (rows×cols), cells a beam cannot pass (occupied or unknown),
        as amcl's ``map_calc_range``.
    obstacle_dist_m : float32 (rows+2 × cols+2), distance from each cell to
        the nearest occupied cell, capped at ``max_dist_m``; a one-cell border
        holds ``max_dist_m`` so clipped off-map lookups read the cap.
    ray_dist_cells : float32 (rows×cols), distance in cells to the nearest
        blocked cell, the step bound for sphere-traced ray casting.
    free_cells : int (K×2) (row, col) of every free cell.
    unknown_edge_share : of the cells next to free space, the share that are
        unknown rather than obstacles: near 1, the map's walls read unknown
        under its thresholds and the likelihood field has little to match.
    """

    resolution_m: float
    origin: Pose2
    free: np.ndarray
    blocked: np.ndarray
    obstacle_dist_m: np.ndarray
    ray_dist_cells: np.ndarray
    free_cells: np.ndarray
    max_dist_m: float
    unknown_edge_share: float = 0.0
    _cos: float = field(init=False, repr=False)
    _sin: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_cos", float(np.cos(self.origin.yaw)))
        object.__setattr__(self, "_sin", float(np.sin(self.origin.yaw)))

    @property
    def shape(self) -> tuple[int, int]:
        return self.free.shape

    def to_grid(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Map-frame metres to continuous grid coordinates in cells (col, row)."""
        dx = x - self.origin.x
        dy = y - self.origin.y
        u = (self._cos * dx + self._sin * dy) / self.resolution_m
        v = (-self._sin * dx + self._cos * dy) / self.resolution_m
        return u, v

    def grid_yaw(self, yaw: np.ndarray) -> np.ndarray:
        """Map-frame heading to grid-frame heading."""
        return yaw - self.origin.yaw

    def from_grid(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Continuous grid coordinates (cells) to map-frame metres."""
        gx = u * self.resolution_m
        gy = v * self.resolution_m
        x = self.origin.x + self._cos * gx - self._sin * gy
        y = self.origin.y + self._sin * gx + self._cos * gy
        return x, y

    def distance_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Capped distance (m) from map-frame points to the nearest obstacle."""
        u, v = self.to_grid(x, y)
        return self.obstacle_dist_m[padded_index(u, v, self.shape)]

    def is_free(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Whether map-frame points lie in free cells (off the map: not free)."""
        u, v = self.to_grid(x, y)
        col = np.floor(u).astype(np.intp)
        row = np.floor(v).astype(np.intp)
        rows, cols = self.shape
        inside = (col >= 0) & (col < cols) & (row >= 0) & (row < rows)
        out = np.zeros(np.shape(x), dtype=bool)
        out[inside] = self.free[row[inside], col[inside]]
        return out

    def sample_free(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` poses (N×3) uniform over free space and heading."""
        pick = self.free_cells[rng.integers(0, len(self.free_cells), size=n)]
        u = pick[:, 1] + rng.random(n)
        v = pick[:, 0] + rng.random(n)
        x, y = self.from_grid(u, v)
        yaw = rng.uniform(-np.pi, np.pi, size=n)
        return np.column_stack([x, y, yaw])


def padded_index(
    u: np.ndarray, v: np.ndarray, shape: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """Indices into a field padded by one cell; off-map points land on the border."""
    rows, cols = shape
    col = np.clip(np.floor(u).astype(np.intp) + 1, 0, cols + 1)
    row = np.clip(np.floor(v).astype(np.intp) + 1, 0, rows + 1)
    return row, col


def build_grid(
    occupancy: np.ndarray,
    resolution_m: float,
    origin: Pose2,
    *,
    occupied_min: int,
    free_max: int,
    max_dist_m: float,
    unknown_walls: str = "no",
) -> LocalizationMap:
    """Prepare an int8 occupancy grid (-1 unknown, 0..100) for localization.

    Parameters
    ----------
    occupancy : int8 (rows×cols), row 0 at the origin's y (OccupancyGrid order).
    resolution_m : metres per cell.
    origin : pose of cell (0, 0)'s corner in the map frame.
    occupied_min, free_max : values ``>= occupied_min`` are obstacles, values in
        ``0..free_max`` are free, the rest (and -1) unknown.
    max_dist_m : cap of the obstacle distance field
        (``laser_likelihood_max_dist``).
    unknown_walls : ``"yes"``: the unknown cells beside free space count as
        obstacles for the distance field too; ``"auto"``: so when most cells
        beside free space are unknown (the walls of a greyscale map under
        its own thresholds); ``"no"``: only occupied cells, as amcl.

    Raises
    ------
    MapError : wrong shape, dtype, values, resolution, or no free cell.
    """
    occ = np.asarray(occupancy)
    if occ.ndim != 2 or occ.shape[0] < 2 or occ.shape[1] < 2:
        raise MapError(
            f"occupancy: expected a 2-D grid of at least 2×2, got {occ.shape}"
        )
    if not np.issubdtype(occ.dtype, np.integer):
        raise MapError(f"occupancy: expected integer cells (int8), got {occ.dtype}")
    bad = (occ < -1) | (occ > 100)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise MapError(
            f"occupancy: expected values -1..100, got {occ[r, c]} at row {r}, col {c}"
        )
    if not np.isfinite(resolution_m) or resolution_m <= 0.0:
        raise MapError(f"resolution_m: expected > 0, got {resolution_m}")
    if free_max >= occupied_min:
        raise MapError(
            f"thresholds: expected free_max < occupied_min, got {free_max} >= "
            f"{occupied_min}"
        )
    occupied = occ >= occupied_min
    free = (occ >= 0) & (occ <= free_max)
    if not free.any():
        raise MapError("occupancy: expected at least one free cell, got none")
    blocked = ~free
    edge = ndimage.binary_dilation(free) & ~free
    edges = int(edge.sum())
    unknown_share = float((edge & ~occupied).sum() / edges) if edges else 0.0
    if unknown_walls == "yes" or (unknown_walls == "auto" and unknown_share > 0.5):
        occupied = occupied | edge
    if occupied.any():
        dist = ndimage.distance_transform_edt(~occupied) * resolution_m
    else:
        dist = np.full(occ.shape, max_dist_m)
    field_m = np.full((occ.shape[0] + 2, occ.shape[1] + 2), max_dist_m, np.float32)
    field_m[1:-1, 1:-1] = np.minimum(dist, max_dist_m)
    ray = ndimage.distance_transform_edt(free).astype(np.float32)
    return LocalizationMap(
        resolution_m=float(resolution_m),
        origin=origin,
        free=free,
        blocked=blocked,
        obstacle_dist_m=field_m,
        ray_dist_cells=ray,
        free_cells=np.argwhere(free),
        max_dist_m=float(max_dist_m),
        unknown_edge_share=unknown_share,
    )


def prepare_grid(
    occupancy: np.ndarray, resolution_m: float, origin: Pose2, cfg: AmclConfig
) -> LocalizationMap:
    """:func:`build_grid` with the ``[amcl]`` configuration's thresholds."""
    return build_grid(
        occupancy,
        resolution_m,
        origin,
        occupied_min=cfg.map.occupied_min,
        free_max=cfg.map.free_max,
        max_dist_m=cfg.laser.likelihood_max_dist,
        unknown_walls=cfg.map.unknown_walls,
    )
