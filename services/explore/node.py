"""Explore: send the robot to the best frontier of the live map until none is left."""

from __future__ import annotations

import logging
import math

from mecanav.config import MecanavConfig
from mecanav.runtime import Node, Sample, ServiceError, Tick
from schemas import (
    CancelRequest,
    Diagnostics,
    NavigateToPoseRequest,
    NavStatus,
    OccupancyGrid,
    Pose,
    PoseStamped,
    PoseWithCovarianceStamped,
)
from schemas.frames import MAP
from services.explore.config import ExploreConfig
from services.explore.core import GridView, choose_frontier, find_frontiers
from services.explore.core.frontiers import Frontier

log = logging.getLogger(__name__)

FINISHED = ("succeeded", "failed", "cancelled")


class Exploration:
    """The explorer's state: the goal under way, failed goals, and the clock."""

    def __init__(self, config: ExploreConfig, started_ns: int) -> None:
        self.config = config
        self.started_ns = started_ns
        self.goal_id = ""
        self.goal: Frontier | None = None
        self.goal_sent_ns = 0
        self.blacklist: list[tuple[float, float]] = []
        # Goals reached: a frontier still there once the robot stands at its
        # goal is one the lidar cannot clear from there (a gap under a
        # cupboard); choosing it again would loop for ever.
        self.visited: list[tuple[float, float]] = []
        self.reached = 0
        self.done_reason = ""

    def fail_goal(self, why: str) -> None:
        assert self.goal is not None
        log.warning(
            "frontier at (%.2f, %.2f) abandoned: %s",
            self.goal.goal_x,
            self.goal.goal_y,
            why,
        )
        self.blacklist.append((self.goal.goal_x, self.goal.goal_y))
        self.goal, self.goal_id = None, ""


def run(config: MecanavConfig, node: Node) -> None:
    """Explore until no reachable frontier is left or the budget runs out."""
    cfg: ExploreConfig = config.explore
    keys = node.keys
    grid: OccupancyGrid | None = None
    pose: PoseWithCovarianceStamped | None = None
    state = Exploration(cfg, node.clock.now_ns())
    events = node.inputs(
        keys.map, keys.slam_pose, keys.nav_status, tick_s=cfg.replan_period_s
    )
    log.info("exploring for at most %.0f s", cfg.budget_s)
    for event in events:
        match event:
            case Sample(message=OccupancyGrid() as latest_map):
                grid = latest_map
            case Sample(message=PoseWithCovarianceStamped() as latest_pose):
                pose = latest_pose
            case Sample(message=NavStatus() as status) if (
                status.goal_id == state.goal_id
            ):
                if status.state == "succeeded":
                    state.reached += 1
                    log.info("frontier %d reached", state.reached)
                    if state.goal is not None:
                        state.visited.append((state.goal.goal_x, state.goal.goal_y))
                    state.goal, state.goal_id = None, ""
                elif status.state in FINISHED:
                    state.fail_goal(
                        f"{status.state}: {status.error_code} {status.message}"
                    )
            case Tick(now_ns=now_ns):
                if grid is None or pose is None:
                    log.info("waiting for the map and the SLAM pose")
                    continue
                if _step(node, state, grid, pose, now_ns):
                    break
    node.publish(
        keys.status("explore"),
        Diagnostics(
            stamp_ns=node.clock.now_ns(),
            service="explore",
            message=state.done_reason or "stopped",
            values={
                "frontiers_reached": state.reached,
                "abandoned": len(state.blacklist),
            },
        ),
    )
    log.info("exploration finished: %s", state.done_reason or "stopped")


def _step(
    node: Node,
    state: Exploration,
    grid: OccupancyGrid,
    pose: PoseWithCovarianceStamped,
    now_ns: int,
) -> bool:
    """One replanning step; True once exploration is over."""
    cfg = state.config
    if (now_ns - state.started_ns) / 1e9 > cfg.budget_s:
        state.done_reason = f"time budget of {cfg.budget_s:.0f} s used up"
        _cancel(node, state)
        return True
    if state.goal is not None:
        if (now_ns - state.goal_sent_ns) / 1e9 > cfg.goal_timeout_s:
            _cancel(node, state)
            state.fail_goal(f"not reached within {cfg.goal_timeout_s:.0f} s")
        return False
    view = GridView(grid.cells_array, grid.resolution_m, grid.origin.x, grid.origin.y)
    robot = pose.pose.pose.position
    frontiers = find_frontiers(
        view,
        robot.x,
        robot.y,
        free_threshold=cfg.free_threshold,
        min_cells=cfg.min_frontier_cells,
        clearance_m=cfg.clearance_m,
        approach_m=cfg.approach_m,
        sensor_range_m=cfg.sensor_range_m,
        gain_weight=cfg.gain_weight,
        cost_weight=cfg.cost_weight,
        avoid=state.blacklist + state.visited,
        avoid_radius_m=cfg.blacklist_radius_m,
    )
    frontier = choose_frontier(
        frontiers, state.blacklist + state.visited, cfg.blacklist_radius_m
    )
    if frontier is None:
        state.done_reason = "no reachable frontier left: the map is complete"
        return True
    request = NavigateToPoseRequest(
        goal=PoseStamped(
            stamp_ns=now_ns,
            frame_id=MAP,
            pose=Pose.planar(frontier.goal_x, frontier.goal_y, frontier.goal_yaw),
        ),
        # A frontier is a direction to look, not a spot to hit exactly.
        xy_tolerance_m=0.15,
        yaw_tolerance_rad=math.radians(20),
    )
    try:
        response = node.call(node.keys.navigate, request, timeout_s=5.0)
    except ServiceError as err:
        log.warning(
            "the planner refused frontier (%.2f, %.2f): %s",
            frontier.goal_x,
            frontier.goal_y,
            err,
        )
        state.blacklist.append((frontier.goal_x, frontier.goal_y))
        return False
    state.goal, state.goal_id, state.goal_sent_ns = frontier, response.goal_id, now_ns
    log.info(
        "to frontier (%.2f, %.2f): gain %.1f m², travel %.1f m, %d candidates",
        frontier.goal_x,
        frontier.goal_y,
        frontier.gain_m2,
        frontier.travel_m,
        len(frontiers),
    )
    return False


def _cancel(node: Node, state: Exploration) -> None:
    if state.goal_id:
        try:
            node.call(
                node.keys.cancel, CancelRequest(goal_id=state.goal_id), timeout_s=2.0
            )
        except ServiceError as err:
            log.warning("could not cancel goal %s: %s", state.goal_id, err)
