"""``mecanav bench planner``: planning and controller times, kinematic missions.

Maps are generated office floors (rooms off corridors, 1 m doors, furniture);
start/goal pairs are drawn with a seeded RNG among free cells far apart.
"""

from __future__ import annotations

import math
import statistics
import time

import numpy as np

from harness.planner import kinematic
from mecanav.benchmark import Metric, Progress
from mecanav.robot import RobotDescription
from mecanav.se2 import Pose2, Twist2
from services.planner.config import PlannerConfig
from services.planner.core import (
    Controller,
    Footprint,
    GlobalCostmap,
    GlobalPlanner,
    GridGeometry,
    LocalCostmap,
    NavState,
    Scan,
    inflation_for,
)
from services.planner.core.path import densify, with_headings

RESOLUTION_M = 0.05


def office_map(
    size_cells: int, resolution_m: float, rng: np.random.Generator
) -> np.ndarray:
    """An int8 occupancy grid (0 free, 100 wall) of rooms off a corridor grid."""
    occ = np.zeros((size_cells, size_cells), dtype=np.int8)
    wall = max(1, round(0.1 / resolution_m))
    door = round(1.0 / resolution_m)
    room = round(5.0 / resolution_m)
    occ[:wall, :] = occ[-wall:, :] = occ[:, :wall] = occ[:, -wall:] = 100
    for pos in range(room, size_cells - wall, room):
        occ[pos : pos + wall, :] = 100
        occ[:, pos : pos + wall] = 100
    # A door in every wall segment between two room corners.
    lines = list(range(room, size_cells - wall, room))
    edges = [wall, *lines, size_cells - wall]
    for pos in lines:
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            if b - a <= door + 2 * wall:
                continue
            start = int(rng.integers(a + wall, b - door - wall + 1))
            occ[pos : pos + wall, start : start + door] = 0
            start = int(rng.integers(a + wall, b - door - wall + 1))
            occ[start : start + door, pos : pos + wall] = 0
    # Furniture: boxes of 0.4..1.2 m, a few per room.
    n_boxes = max(1, (size_cells // room) ** 2 * 2)
    side = rng.integers(
        round(0.4 / resolution_m), round(1.2 / resolution_m), (n_boxes, 2)
    )
    corner = rng.integers(0, size_cells, (n_boxes, 2))
    for (r, c), (h, w) in zip(corner, side, strict=True):
        occ[r : r + h, c : c + w] = 100
    return occ


def footprint_of(robot: RobotDescription, cfg: PlannerConfig) -> Footprint:
    pad = 2.0 * cfg.costmap.footprint_padding_m
    return Footprint(
        length_m=robot.footprint.length_m + pad, width_m=robot.footprint.width_m + pad
    )


def global_costmap(occ: np.ndarray, cfg: PlannerConfig, robot: RobotDescription):
    geo = GridGeometry(
        resolution_m=RESOLUTION_M,
        origin_x_m=0.0,
        origin_y_m=0.0,
        rows=occ.shape[0],
        cols=occ.shape[1],
    )
    c = cfg.costmap
    return GlobalCostmap(
        occ,
        geo,
        footprint=footprint_of(robot, cfg),
        occupied_threshold=c.occupied_threshold,
        obstacle_range_m=c.obstacle_range_m,
        raytrace_range_m=c.raytrace_range_m,
        inflation_radius_m=c.inflation_radius_m,
        cost_scaling_factor=c.cost_scaling_factor,
        track_unknown_space=cfg.global_costmap.track_unknown_space,
    ).costmap()


def _plan_times_ms(
    size_cells: int, pairs: int, cfg: PlannerConfig, robot: RobotDescription
) -> list[float]:
    rng = np.random.default_rng(size_cells)
    costmap = global_costmap(office_map(size_cells, RESOLUTION_M, rng), cfg, robot)
    free = np.argwhere(costmap.cost == 0)
    planner = GlobalPlanner(cfg.global_planner)
    geo = costmap.geometry
    span_m = size_cells * RESOLUTION_M
    times = []
    while len(times) < pairs:
        a, b = free[rng.integers(len(free), size=2)]
        ax, ay = geo.cell_to_world(a[0], a[1])
        bx, by = geo.cell_to_world(b[0], b[1])
        # "Across the map": start and goal at least half the map apart.
        if math.hypot(bx - ax, by - ay) < 0.5 * span_m:
            continue
        t0 = time.perf_counter()
        planner.plan(costmap, Pose2(float(ax), float(ay)), Pose2(float(bx), float(by)))
        times.append(1e3 * (time.perf_counter() - t0))
    return times


def _controller_times_ms(
    cycles: int, cfg: PlannerConfig, robot: RobotDescription
) -> list[float]:
    """Cycles of the controller following a path past an unmapped box."""
    c = cfg.costmap
    local = LocalCostmap(
        width_m=cfg.local_costmap.width_m,
        height_m=cfg.local_costmap.height_m,
        resolution_m=cfg.local_costmap.resolution_m,
        footprint=footprint_of(robot, cfg),
        obstacle_range_m=c.obstacle_range_m,
        raytrace_range_m=c.raytrace_range_m,
        inflation_radius_m=c.inflation_radius_m,
        cost_scaling_factor=c.cost_scaling_factor,
        track_unknown_space=cfg.local_costmap.track_unknown_space,
    )
    angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    # A wall 2 m to the left and a 0.3 m box 2 m ahead, seen from the origin.
    with np.errstate(divide="ignore"):
        wall = np.where(angles > 0, 2.0 / np.sin(angles), np.inf)
    ranges = np.where(np.abs(angles) < 0.07, 1.85, wall)
    scan = Scan(ranges_m=ranges, angles_rad=angles, range_min_m=0.13, range_max_m=8.0)
    footprint = footprint_of(robot, cfg)
    inflation = inflation_for(footprint, c.inflation_radius_m, c.cost_scaling_factor)
    controller = Controller(cfg.controller, robot.limits, footprint, inflation)
    goal = Pose2(4.0, 0.0, math.pi / 2)
    path = with_headings(densify(np.array([[0.0, 0.0], [4.0, 0.0]]), 0.05), goal.yaw)
    controller.set_plan(path)
    pose = np.zeros(3)
    velocity = Twist2()
    times = []
    for _ in range(cycles):
        p = Pose2(*pose)
        t0 = time.perf_counter()
        local.update_pose(p)
        local.update_scan(scan, Pose2(0.0, 0.0, 0.0))
        result = controller.compute(p, velocity, local.costmap())
        times.append(1e3 * (time.perf_counter() - t0))
        velocity = result.command
        dt = controller.dt_s
        c_, s_ = math.cos(pose[2]), math.sin(pose[2])
        pose = pose + dt * np.array(
            [
                c_ * velocity.vx - s_ * velocity.vy,
                s_ * velocity.vx + c_ * velocity.vy,
                velocity.wz,
            ]
        )
    return times


def run(progress: Progress) -> dict[str, Metric]:
    """Median planning times on office maps and the controller's cycle time."""
    cfg = PlannerConfig()
    robot = RobotDescription()
    metrics = {}
    for size, pairs, target in ((2048, 7, 250.0), (400, 21, 20.0)):
        progress(f"planning on a {size}² office map, {pairs} start/goal pairs")
        times = _plan_times_ms(size, pairs, cfg, robot)
        metrics[f"global_plan_ms_{size}"] = Metric(
            value=statistics.median(times), unit="ms", target=target, better="lower"
        )
        metrics[f"global_plan_ms_{size}_max"] = Metric(
            value=max(times), unit="ms", better="lower"
        )
    progress("controller: 200 cycles past an unmapped box (local costmap + DWA)")
    times = _controller_times_ms(200, cfg, robot)
    metrics["controller_cycle_ms_median"] = Metric(
        value=statistics.median(times), unit="ms", target=25.0, better="lower"
    )
    metrics["controller_cycle_ms_p95"] = Metric(
        value=float(np.percentile(times, 95)), unit="ms", better="lower"
    )
    metrics.update(_kinematic_missions(10, cfg, robot, progress))
    return metrics


def _kinematic_missions(
    count: int, cfg: PlannerConfig, robot: RobotDescription, progress: Progress
) -> dict[str, Metric]:
    """Planner-only missions: exact base, ideal laser, boxes missing from the map."""
    rng = np.random.default_rng(11)
    occ, world = kinematic.office_world(200, RESOLUTION_M, rng, office_map)
    pairs = kinematic.mission_pairs(world, count, rng, min_m=4.0)
    results = []
    for i, (start, goal) in enumerate(pairs):
        result = kinematic.run_mission(cfg, robot, occ, world, start, goal)
        progress(
            f"kinematic mission {i + 1}/{count}: {result.state.value} "
            f"{result.error_code} {result.final_error_m:.3f} m "
            f"{math.degrees(result.final_yaw_error_rad):.2f}°"
        )
        results.append(result)
    ok = [r for r in results if r.state is NavState.SUCCEEDED]
    lower_bound = [r.straight_line_m / robot.limits.max_vel_x for r in ok]
    return {
        "kinematic_success_rate": Metric(
            value=len(ok) / count, unit="", better="higher"
        ),
        "kinematic_collisions": Metric(
            value=float(sum(r.collided for r in results)), unit="", better="lower"
        ),
        "kinematic_final_error_median_m": Metric(
            value=statistics.median(r.final_error_m for r in ok) if ok else math.nan,
            unit="m",
            better="lower",
        ),
        "kinematic_final_yaw_error_median_deg": Metric(
            value=statistics.median(
                abs(math.degrees(r.final_yaw_error_rad)) for r in ok
            )
            if ok
            else math.nan,
            unit="deg",
            better="lower",
        ),
        "kinematic_time_ratio_vs_straight_line": Metric(
            value=statistics.median(
                r.duration_s / b for r, b in zip(ok, lower_bound, strict=True)
            )
            if ok
            else math.nan,
            unit="",
            better="lower",
        ),
    }
