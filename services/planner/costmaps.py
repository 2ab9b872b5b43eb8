"""The planner's two costmaps: built from the map and the robot's footprint,
marked by scans, published at their rates."""

from __future__ import annotations

import logging

from mecanav.config import MecanavConfig
from mecanav.deskew import mid_revolution_ns
from mecanav.runtime import Node
from schemas import LaserScan, OccupancyGrid
from services.planner import wire
from services.planner.core import (
    Costmap,
    Footprint,
    GlobalCostmap,
    InvalidInput,
    LocalCostmap,
)
from services.planner.lookup import Lookup

log = logging.getLogger("services.planner.node")


class Costmaps:
    """The global costmap (from ``map``, None before one came) and the local
    one around the robot, and when each is published next."""

    def __init__(self, config: MecanavConfig, node: Node) -> None:
        self.cfg = config.planner
        self.node = node
        pad = 2.0 * self.cfg.costmap.footprint_padding_m
        body = config.robot.footprint
        self.footprint = Footprint(
            length_m=body.length_m + pad, width_m=body.width_m + pad
        )
        c = self.cfg.costmap
        self.local = LocalCostmap(
            width_m=self.cfg.local_costmap.width_m,
            height_m=self.cfg.local_costmap.height_m,
            resolution_m=self.cfg.local_costmap.resolution_m,
            footprint=self.footprint,
            obstacle_range_m=c.obstacle_range_m,
            raytrace_range_m=c.raytrace_range_m,
            inflation_radius_m=c.inflation_radius_m,
            cost_scaling_factor=c.cost_scaling_factor,
            track_unknown_space=self.cfg.local_costmap.track_unknown_space,
        )
        self.global_costmap: GlobalCostmap | None = None
        self.next_local_ns = 0
        self.next_global_ns = 0

    def controller_footprint(self) -> Footprint:
        """The footprint the controller keeps clear: the collision monitor's stop
        zone on top of the padded one, so the monitor never vetoes the motion the
        controller chose (on the stack the two deadlocked beside a bag in a
        doorway until the navigator gave up with NoProgress).
        """
        safety = self.cfg.safety
        # One more padding on top: the grid resolves contact no finer.
        pad = safety.stop_margin_m + self.cfg.costmap.footprint_padding_m
        margin = 2.0 * pad if safety.enabled else 0.0
        return Footprint(
            length_m=self.footprint.length_m + margin,
            width_m=self.footprint.width_m + margin,
        )

    def on_map(self, grid: OccupancyGrid) -> None:
        try:
            geometry = wire.grid_geometry(grid)
        except InvalidInput as err:
            log.error("map ignored: %s", err)
            return
        c = self.cfg.costmap
        self.global_costmap = GlobalCostmap(
            grid.cells_array,
            geometry,
            footprint=self.footprint,
            occupied_threshold=c.occupied_threshold,
            obstacle_range_m=c.obstacle_range_m,
            raytrace_range_m=c.raytrace_range_m,
            inflation_radius_m=c.inflation_radius_m,
            cost_scaling_factor=c.cost_scaling_factor,
            track_unknown_space=self.cfg.global_costmap.track_unknown_space,
        )
        log.info("map %d x %d at %.3f m", grid.width, grid.height, grid.resolution_m)
        try:
            self.local.set_static_map(self.global_costmap.static_cost, geometry)
        except InvalidInput as err:
            log.warning("local costmap runs without the map: %s", err)
        self.publish(
            self.node.keys.costmap, self.global_costmap.costmap(), grid.stamp_ns
        )

    def on_scan(self, scan: LaserScan, lookup: Lookup) -> None:
        """Mark and clear both costmaps with ``scan``, from where the robot
        was in the middle of its revolution (nothing without a pose then)."""
        robot = lookup.pose(mid_revolution_ns(scan))
        if robot is None:
            return
        laser = lookup.laser_pose(robot)
        observation = lookup.observation(scan)
        self.local.update_pose(robot)
        self.local.update_scan(observation, laser)
        if self.global_costmap is not None:
            self.global_costmap.update_scan(observation, laser)

    def clear_obstacles(self) -> None:
        """move_base's clear_costmap_recovery: both costmaps forget what
        scans marked (stale marks from a poor pose can block the goal)."""
        self.local.clear()
        if self.global_costmap is not None:
            self.global_costmap.clear_obstacles()

    def publish_due(self, now_ns: int, local: Costmap) -> None:
        """Publish each costmap whose period has passed."""
        keys = self.node.keys
        if now_ns >= self.next_local_ns:
            self.next_local_ns = now_ns + int(
                1e9 / self.cfg.local_costmap.publish_frequency_hz
            )
            self.publish(keys.local_costmap, local, now_ns)
        if now_ns >= self.next_global_ns and self.global_costmap is not None:
            self.next_global_ns = now_ns + int(
                1e9 / self.cfg.global_costmap.update_frequency_hz
            )
            self.publish(keys.costmap, self.global_costmap.costmap(), now_ns)

    def publish(self, topic, costmap: Costmap, now_ns: int) -> None:
        factor = self.cfg.display_downsample
        grid = wire.costmap_grid(costmap, factor, now_ns, self.cfg.global_frame)
        self.node.publish(topic, grid)
