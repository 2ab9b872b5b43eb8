"""The obstacle layer: marks laser hits and clears the cells the beams crossed.

costmap_2d ``ObstacleLayer`` semantics: every beam first clears the cells it
crossed, out to ``raytrace_range`` (beams with no return clear their whole
length), then every hit within ``obstacle_range`` is marked lethal. Rays are
traced by sampling every half cell, vectorised over all beams.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mecanav.se2 import Pose2

from .costmap import FREE_SPACE, LETHAL, NO_INFORMATION
from .errors import InvalidInput
from .geometry import GridGeometry


@dataclass(frozen=True, slots=True)
class Scan:
    """One laser scan in the laser frame: metres and radians.

    ``ranges_m`` may hold inf (no return) or nan (invalid); returns outside
    [range_min_m, range_max_m] count as no return when long, invalid when short.
    """

    ranges_m: np.ndarray
    angles_rad: np.ndarray
    range_min_m: float
    range_max_m: float

    def __post_init__(self) -> None:
        if np.shape(self.ranges_m) != np.shape(self.angles_rad) or (
            np.ndim(self.ranges_m) != 1
        ):
            raise InvalidInput(
                "scan ranges and angles must be 1-D arrays of one length, got "
                f"{np.shape(self.ranges_m)} and {np.shape(self.angles_rad)}"
            )


@dataclass(frozen=True, slots=True)
class CellBounds:
    """A half-open window of cells ``[row0, row1) × [col0, col1)``."""

    row0: int
    row1: int
    col0: int
    col1: int

    @property
    def empty(self) -> bool:
        return self.row0 >= self.row1 or self.col0 >= self.col1


class ObstacleLayer:
    """Lethal / free / unknown cells seen by the laser, on a fixed grid."""

    def __init__(
        self,
        geometry: GridGeometry,
        obstacle_range_m: float,
        raytrace_range_m: float,
    ) -> None:
        self.geometry = geometry
        self.obstacle_range_m = obstacle_range_m
        self.raytrace_range_m = raytrace_range_m
        self._cost = np.full(geometry.shape, NO_INFORMATION, dtype=np.uint8)

    @property
    def cost(self) -> np.ndarray:
        """A read-only view of the layer's cells (0, 254 or 255)."""
        view = self._cost.view()
        view.setflags(write=False)
        return view

    def reset(self) -> None:
        """Forget everything seen (recovery: clear the costmap)."""
        self._cost.fill(NO_INFORMATION)

    def shift(self, d_rows: int, d_cols: int) -> None:
        """Move the window by whole cells: content moves by (−d_rows, −d_cols)."""
        rows, cols = self.geometry.shape
        moved = np.full_like(self._cost, NO_INFORMATION)
        src_r = slice(max(0, d_rows), min(rows, rows + d_rows))
        dst_r = slice(max(0, -d_rows), min(rows, rows - d_rows))
        src_c = slice(max(0, d_cols), min(cols, cols + d_cols))
        dst_c = slice(max(0, -d_cols), min(cols, cols - d_cols))
        if src_r.start < src_r.stop and src_c.start < src_c.stop:
            moved[dst_r, dst_c] = self._cost[src_r, src_c]
        self._cost = moved

    def move_to(self, geometry: GridGeometry) -> None:
        """Re-anchor to ``geometry`` (same size and resolution), keeping the overlap."""
        res = self.geometry.resolution_m
        d_cols = round((geometry.origin_x_m - self.geometry.origin_x_m) / res)
        d_rows = round((geometry.origin_y_m - self.geometry.origin_y_m) / res)
        self.shift(d_rows, d_cols)
        self.geometry = geometry

    def update(self, scan: Scan, laser_pose: Pose2) -> CellBounds:
        """Clear along the beams, then mark the hits; return the touched cells.

        Parameters
        ----------
        scan : the scan in the laser frame.
        laser_pose : the laser's pose in this layer's frame at the scan's stamp.
        """
        geo = self.geometry
        ranges = np.asarray(scan.ranges_m, dtype=np.float64)
        angles = np.asarray(scan.angles_rad, dtype=np.float64) + laser_pose.yaw
        valid = np.isfinite(ranges) & (ranges >= scan.range_min_m)
        no_return = (np.isinf(ranges) & (ranges > 0)) | (
            valid & (ranges > scan.range_max_m)
        )
        hit = valid & ~no_return
        clear_len = np.where(
            no_return,
            min(self.raytrace_range_m, scan.range_max_m),
            np.minimum(np.where(hit, ranges, 0.0), self.raytrace_range_m),
        )
        cos_a, sin_a = np.cos(angles), np.sin(angles)

        step = 0.5 * geo.resolution_m
        n_steps = int(np.ceil(clear_len.max(initial=0.0) / step))
        if n_steps > 0:
            s = np.arange(n_steps) * step
            along = s[None, :] < clear_len[:, None]
            xs = laser_pose.x + cos_a[:, None] * s[None, :]
            ys = laser_pose.y + sin_a[:, None] * s[None, :]
            row, col = geo.world_to_cell(xs[along], ys[along])
            # A beam never clears the cell of its own hit.
            hx = laser_pose.x + cos_a * np.where(hit, ranges, np.nan)
            hy = laser_pose.y + sin_a * np.where(hit, ranges, np.nan)
            beam = np.broadcast_to(np.arange(ranges.size)[:, None], along.shape)[along]
            hrow, hcol = geo.world_to_cell(
                np.nan_to_num(hx, nan=-1e9), np.nan_to_num(hy, nan=-1e9)
            )
            keep = geo.contains(row, col) & ~((row == hrow[beam]) & (col == hcol[beam]))
            self._cost[row[keep], col[keep]] = FREE_SPACE

        mark = hit & (ranges <= self.obstacle_range_m)
        mrow, mcol = geo.world_to_cell(
            laser_pose.x + cos_a[mark] * ranges[mark],
            laser_pose.y + sin_a[mark] * ranges[mark],
        )
        inside = geo.contains(mrow, mcol)
        self._cost[mrow[inside], mcol[inside]] = LETHAL

        reach = max(self.raytrace_range_m, self.obstacle_range_m)
        r0, c0 = geo.world_to_cell(laser_pose.x - reach, laser_pose.y - reach)
        r1, c1 = geo.world_to_cell(laser_pose.x + reach, laser_pose.y + reach)
        return CellBounds(
            row0=max(0, int(r0)),
            row1=min(geo.rows, int(r1) + 1),
            col0=max(0, int(c0)),
            col1=min(geo.cols, int(c1) + 1),
        )
