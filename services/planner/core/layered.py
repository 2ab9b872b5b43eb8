"""Layered costmaps: the map-sized global one and the rolling local window.

Layers combine as costmap_2d's ``updateWithMax``: the obstacle layer's lethal
cells override, its free cells only overwrite unknown; then inflation runs on
the result. The global costmap re-inflates only around what a scan changed.
"""

from __future__ import annotations

import math

import numpy as np

from mecanav.se2 import Pose2

from .costmap import FREE_SPACE, LETHAL, NO_INFORMATION, Costmap, static_layer
from .errors import InvalidInput
from .footprint import Footprint
from .geometry import GridGeometry
from .inflation import Inflation, inflate
from .obstacle import CellBounds, ObstacleLayer, Scan


def combine(static: np.ndarray | None, obstacle: np.ndarray) -> np.ndarray:
    """Static costs overlaid with obstacle-layer observations (a new array)."""
    if static is None:
        return obstacle.copy()
    out = static.copy()
    out[(obstacle == FREE_SPACE) & (out == NO_INFORMATION)] = FREE_SPACE
    out[obstacle == LETHAL] = LETHAL
    return out


def inflation_for(
    footprint: Footprint, inflation_radius_m: float, cost_scaling_factor: float
) -> Inflation:
    """The inflation around ``footprint``: inscribed radius from its sides."""
    return Inflation(
        inscribed_radius_m=footprint.inscribed_radius_m,
        inflation_radius_m=max(inflation_radius_m, footprint.inscribed_radius_m),
        cost_scaling_factor=cost_scaling_factor,
    )


class GlobalCostmap:
    """Static layer from the map + obstacle layer from scans + inflation."""

    def __init__(
        self,
        occupancy: np.ndarray,
        geometry: GridGeometry,
        *,
        footprint: Footprint,
        occupied_threshold: int,
        obstacle_range_m: float,
        raytrace_range_m: float,
        inflation_radius_m: float,
        cost_scaling_factor: float,
        track_unknown_space: bool = True,
    ) -> None:
        if np.shape(occupancy) != geometry.shape:
            raise InvalidInput(
                f"occupancy grid shape {np.shape(occupancy)} does not match its "
                f"geometry {geometry.shape}"
            )
        self.geometry = geometry
        self._static = static_layer(occupancy, occupied_threshold)
        if not track_unknown_space:
            self._static[self._static == NO_INFORMATION] = FREE_SPACE
        self._obstacles = ObstacleLayer(geometry, obstacle_range_m, raytrace_range_m)
        self._inflation = inflation_for(
            footprint, inflation_radius_m, cost_scaling_factor
        )
        self._master = inflate(self._static, geometry.resolution_m, self._inflation)
        self._snapshot: Costmap | None = None

    @property
    def static_cost(self) -> np.ndarray:
        """A read-only view of the map's layer (0 free, 254 lethal, 255)."""
        view = self._static.view()
        view.setflags(write=False)
        return view

    @property
    def obstacle_cost(self) -> np.ndarray:
        """A read-only view of the obstacle layer (0 seen free, 254 hit, 255)."""
        return self._obstacles.cost

    def update_scan(self, scan: Scan, laser_pose: Pose2) -> CellBounds:
        """Fold one scan in; return the window whose costs may have changed."""
        touched = self._obstacles.update(scan, laser_pose)
        if touched.empty:
            return touched
        self._snapshot = None
        geo = self.geometry
        reach = math.ceil(self._inflation.inflation_radius_m / geo.resolution_m) + 1
        changed = CellBounds(
            row0=max(0, touched.row0 - reach),
            row1=min(geo.rows, touched.row1 + reach),
            col0=max(0, touched.col0 - reach),
            col1=min(geo.cols, touched.col1 + reach),
        )
        # Costs in `changed` depend on obstacles up to one more reach away.
        r0, r1 = max(0, changed.row0 - reach), min(geo.rows, changed.row1 + reach)
        c0, c1 = max(0, changed.col0 - reach), min(geo.cols, changed.col1 + reach)
        base = combine(self._static[r0:r1, c0:c1], self._obstacles.cost[r0:r1, c0:c1])
        inflated = inflate(base, geo.resolution_m, self._inflation)
        self._master[changed.row0 : changed.row1, changed.col0 : changed.col1] = (
            inflated[
                changed.row0 - r0 : changed.row1 - r0,
                changed.col0 - c0 : changed.col1 - c0,
            ]
        )
        return changed

    def clear_obstacles(self) -> None:
        """Forget every scan (recovery); the map's obstacles stay."""
        self._obstacles.reset()
        self._master = inflate(
            self._static, self.geometry.resolution_m, self._inflation
        )
        self._snapshot = None

    def costmap(self) -> Costmap:
        """A read-only snapshot of the master costs (one copy per change)."""
        if self._snapshot is None:
            cost = self._master.copy()
            cost.setflags(write=False)
            self._snapshot = Costmap(cost=cost, geometry=self.geometry)
        return self._snapshot


class LocalCostmap:
    """A rolling window centred on the robot: obstacle layer from scans + inflation.

    With ``set_static_map`` the map's obstacles are laid under the scans'
    (the seed ran its local costmap without them, and drove into what its
    laser had not marked yet); the window's cells then align with the map's.
    """

    def __init__(
        self,
        *,
        width_m: float,
        height_m: float,
        resolution_m: float,
        footprint: Footprint,
        obstacle_range_m: float,
        raytrace_range_m: float,
        inflation_radius_m: float,
        cost_scaling_factor: float,
        track_unknown_space: bool = False,
        center: Pose2 | None = None,
    ) -> None:
        self._cols = max(1, round(width_m / resolution_m))
        self._rows = max(1, round(height_m / resolution_m))
        self._resolution_m = resolution_m
        self._track_unknown = track_unknown_space
        self._static: np.ndarray | None = None
        self._static_geometry: GridGeometry | None = None
        self._anchor = (0.0, 0.0)
        self._inflation = inflation_for(
            footprint, inflation_radius_m, cost_scaling_factor
        )
        self._obstacles = ObstacleLayer(
            self._window(center or Pose2(0.0, 0.0)),
            obstacle_range_m,
            raytrace_range_m,
        )
        self._master: np.ndarray | None = None

    @property
    def geometry(self) -> GridGeometry:
        return self._obstacles.geometry

    def _window(self, center: Pose2) -> GridGeometry:
        # Origins snap to whole cells of the frame so cells never resample.
        res = self._resolution_m
        ax, ay = self._anchor
        ox = ax + math.floor((center.x - 0.5 * self._cols * res - ax) / res) * res
        oy = ay + math.floor((center.y - 0.5 * self._rows * res - ay) / res) * res
        return GridGeometry(
            resolution_m=res,
            origin_x_m=ox,
            origin_y_m=oy,
            rows=self._rows,
            cols=self._cols,
        )

    def set_static_map(self, static_cost: np.ndarray, geometry: GridGeometry) -> None:
        """Lay the map's lethal cells (``static_layer`` costs) under the scans.

        The map must have the window's resolution; observations so far are
        dropped, as the window re-aligns to the map's cells.
        """
        if not math.isclose(geometry.resolution_m, self._resolution_m):
            raise InvalidInput(
                f"static map resolution {geometry.resolution_m} m differs from the "
                f"local costmap's {self._resolution_m} m"
            )
        self._static = static_cost == LETHAL
        self._static_geometry = geometry
        self._anchor = (geometry.origin_x_m, geometry.origin_y_m)
        centre = self.geometry
        self._obstacles.reset()
        self._obstacles.geometry = self._window(
            Pose2(
                centre.origin_x_m + 0.5 * centre.cols * self._resolution_m,
                centre.origin_y_m + 0.5 * centre.rows * self._resolution_m,
            )
        )
        self._master = None

    def _static_window(self) -> np.ndarray | None:
        """The map's lethal cells under the window (bool), or None."""
        if self._static is None:
            return None
        win, geo = self.geometry, self._static_geometry
        assert geo is not None  # set with self._static
        res = self._resolution_m
        r0 = round((win.origin_y_m - geo.origin_y_m) / res)
        c0 = round((win.origin_x_m - geo.origin_x_m) / res)
        out = np.zeros(win.shape, dtype=bool)
        rs, re = max(r0, 0), min(r0 + win.rows, geo.rows)
        cs, ce = max(c0, 0), min(c0 + win.cols, geo.cols)
        if rs < re and cs < ce:
            out[rs - r0 : re - r0, cs - c0 : ce - c0] = self._static[rs:re, cs:ce]
        return out

    def update_pose(self, robot_pose: Pose2) -> None:
        """Recentre the window on the robot, keeping what still overlaps."""
        window = self._window(robot_pose)
        if window != self.geometry:
            self._obstacles.move_to(window)
            self._master = None

    def update_scan(self, scan: Scan, laser_pose: Pose2) -> None:
        """Fold one scan in (the laser pose in the window's frame)."""
        self._obstacles.update(scan, laser_pose)
        self._master = None

    def clear(self) -> None:
        """Forget every observation (recovery: clear the local costmap)."""
        self._obstacles.reset()
        self._master = None

    def costmap(self) -> Costmap:
        """A read-only snapshot of the window's costs."""
        if self._master is None:
            base = self._obstacles.cost.copy()
            if not self._track_unknown:
                base[base == NO_INFORMATION] = FREE_SPACE
            static = self._static_window()
            if static is not None:
                base[static] = LETHAL
            master = inflate(base, self._resolution_m, self._inflation)
            master.setflags(write=False)
            self._master = master
        return Costmap(cost=self._master, geometry=self.geometry)
