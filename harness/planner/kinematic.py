"""Closed-loop planner missions on a perfect holonomic model in a grid world.

No processes and no Zenoh: the planner's cores (costmaps from ray-cast scans,
navigator, controller) drive an exact kinematic base through a world that
holds obstacles its map does not. The full-stack ``mecanav bench missions``
adds the simulator, drivers and localization; this isolates the planner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mecanav.robot import RobotDescription
from mecanav.se2 import Pose2, Twist2, wrap_angle
from services.planner.config import PlannerConfig
from services.planner.core import (
    Controller,
    Footprint,
    GlobalCostmap,
    GlobalPlanner,
    GridGeometry,
    LocalCostmap,
    Navigator,
    NavState,
    Scan,
    inflation_for,
)
from services.planner.core.rollout import rollout


@dataclass(frozen=True, slots=True)
class MissionResult:
    """How one mission ended: state, final errors, collision, durations (s)."""

    state: NavState
    error_code: str
    final_error_m: float
    final_yaw_error_rad: float
    collided: bool
    duration_s: float
    straight_line_m: float


class GridWorld:
    """The true world: an occupancy grid the laser sees (and the robot can hit)."""

    def __init__(self, occupied: np.ndarray, geometry: GridGeometry) -> None:
        self.occupied = occupied
        self.geometry = geometry

    def scan(self, laser: Pose2, beams: int, range_max_m: float) -> Scan:
        """An ideal scan from ``laser``: first occupied cell along each beam."""
        geo = self.geometry
        angles = np.linspace(-math.pi, math.pi, beams, endpoint=False)
        s = np.arange(0.13, range_max_m, 0.5 * geo.resolution_m)
        x = laser.x + np.cos(angles + laser.yaw)[:, None] * s[None, :]
        y = laser.y + np.sin(angles + laser.yaw)[:, None] * s[None, :]
        row, col = geo.world_to_cell(x, y)
        inside = geo.contains(row, col)
        hit = np.zeros(row.shape, dtype=bool)
        hit[inside] = self.occupied[row[inside], col[inside]]
        first = np.argmax(hit, axis=1)
        ranges = np.where(hit.any(axis=1), s[first], np.inf)
        return Scan(
            ranges_m=ranges,
            angles_rad=angles,
            range_min_m=0.13,
            range_max_m=range_max_m,
        )

    def collides(self, pose: np.ndarray, footprint: Footprint) -> bool:
        """Whether the footprint rectangle covers any occupied cell centre."""
        geo = self.geometry
        hl, hw = 0.5 * footprint.length_m, 0.5 * footprint.width_m
        u, v = np.meshgrid(
            np.linspace(-hl, hl, 21), np.linspace(-hw, hw, 21), indexing="ij"
        )
        c, s = math.cos(pose[2]), math.sin(pose[2])
        row, col = geo.world_to_cell(pose[0] + c * u - s * v, pose[1] + s * u + c * v)
        inside = geo.contains(row, col)
        return bool(self.occupied[row[inside], col[inside]].any() or not inside.all())


def run_mission(
    cfg: PlannerConfig,
    robot: RobotDescription,
    map_occupancy: np.ndarray,
    world: GridWorld,
    start: Pose2,
    goal: Pose2,
    time_limit_s: float = 120.0,
) -> MissionResult:
    """Drive from ``start`` to ``goal``; the map is what the planner is given."""
    c = cfg.costmap
    body = Footprint(length_m=robot.footprint.length_m, width_m=robot.footprint.width_m)
    footprint = Footprint(
        length_m=robot.footprint.length_m + 2 * c.footprint_padding_m,
        width_m=robot.footprint.width_m + 2 * c.footprint_padding_m,
    )
    common = dict(
        footprint=footprint,
        obstacle_range_m=c.obstacle_range_m,
        raytrace_range_m=c.raytrace_range_m,
        inflation_radius_m=c.inflation_radius_m,
        cost_scaling_factor=c.cost_scaling_factor,
    )
    global_map = GlobalCostmap(
        map_occupancy,
        world.geometry,
        occupied_threshold=c.occupied_threshold,
        track_unknown_space=cfg.global_costmap.track_unknown_space,
        **common,
    )
    local = LocalCostmap(
        width_m=cfg.local_costmap.width_m,
        height_m=cfg.local_costmap.height_m,
        resolution_m=cfg.local_costmap.resolution_m,
        track_unknown_space=cfg.local_costmap.track_unknown_space,
        center=start,
        **common,
    )
    local.set_static_map(global_map.static_cost, world.geometry)
    inflation = inflation_for(footprint, c.inflation_radius_m, c.cost_scaling_factor)
    controller = Controller(cfg.controller, robot.limits, footprint, inflation)
    navigator = Navigator(
        cfg, GlobalPlanner(cfg.global_planner), controller, robot.limits
    )
    dt = 1.0 / cfg.controller.frequency_hz
    scan_every = max(1, round(cfg.controller.frequency_hz / 7.0))  # ~7 Hz lidar
    pose = np.array([start.x, start.y, start.yaw])
    velocity = Twist2()
    collided = False
    navigator.start(goal, 0.0)
    m = robot.laser
    t, k = 0.0, 0
    while t < time_limit_s:
        here = Pose2(*pose)
        if k % scan_every == 0:
            cy, sy = math.cos(pose[2]), math.sin(pose[2])
            laser = Pose2(
                pose[0] + cy * m.x - sy * m.y,
                pose[1] + sy * m.x + cy * m.y,
                pose[2] + m.yaw,
            )
            scan = world.scan(laser, 360, 8.0)
            local.update_pose(here)
            local.update_scan(scan, laser)
            global_map.update_scan(scan, laser)
        local.update_pose(here)
        step = navigator.tick(t, here, velocity, global_map.costmap(), local.costmap())
        if step.clear_local_costmap:
            local.clear()
        velocity = step.command
        u = np.array([[velocity.vx, velocity.vy, velocity.wz]])
        pose = rollout(Pose2(*pose), u, np.array([dt]))[0, 0]
        collided |= world.collides(pose, body)
        t += dt
        k += 1
        if step.status.state in (NavState.SUCCEEDED, NavState.FAILED):
            break
    status = navigator.status()
    return MissionResult(
        state=status.state,
        error_code=status.error_code,
        final_error_m=math.hypot(goal.x - pose[0], goal.y - pose[1]),
        final_yaw_error_rad=float(wrap_angle(goal.yaw - pose[2])),
        collided=collided,
        duration_s=t,
        straight_line_m=math.hypot(goal.x - start.x, goal.y - start.y),
    )


def office_world(
    size_cells: int, resolution_m: float, rng: np.random.Generator, office_map
) -> tuple[np.ndarray, GridWorld]:
    """The map, and a world with boxes the map does not show."""
    occ = office_map(size_cells, resolution_m, rng)
    world = occ >= 65
    side = round(0.4 / resolution_m)
    for _ in range(max(2, (size_cells // 100) ** 2)):
        r, c = rng.integers(side, size_cells - 2 * side, 2)
        world[r : r + side, c : c + side] = True
    geometry = GridGeometry(resolution_m, 0.0, 0.0, size_cells, size_cells)
    return occ, GridWorld(world, geometry)


def mission_pairs(world: GridWorld, count: int, rng: np.random.Generator, min_m: float):
    """Start and goal poses well clear (0.6 m) of anything in the world."""
    from scipy import ndimage

    geo = world.geometry
    clearance = ndimage.distance_transform_edt(~world.occupied) * geo.resolution_m
    free = np.argwhere(clearance > 0.6)
    pairs = []
    while len(pairs) < count:
        a, b = free[rng.integers(len(free), size=2)]
        ax, ay = geo.cell_to_world(a[0], a[1])
        bx, by = geo.cell_to_world(b[0], b[1])
        if math.hypot(bx - ax, by - ay) < min_m:
            continue
        yaw_a, yaw_b = rng.uniform(-math.pi, math.pi, 2)
        pairs.append(
            (Pose2(float(ax), float(ay), yaw_a), Pose2(float(bx), float(by), yaw_b))
        )
    return pairs
