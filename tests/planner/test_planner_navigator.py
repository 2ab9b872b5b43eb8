"""Navigate-to-pose, closed loop with a perfect kinematic model and perfect sensing
(the local costmap is the global one)."""

import math

import numpy as np

from mecanav.robot import RobotDescription
from services.planner.config import PlannerConfig
from services.planner.core import (
    LETHAL,
    Controller,
    Costmap,
    Footprint,
    GlobalCostmap,
    GlobalPlanner,
    GridGeometry,
    Navigator,
    NavState,
    Pose2D,
    Velocity,
    inflate,
    inflation_for,
)
from services.planner.core.geometry import wrap_angle
from services.planner.core.rollout import rollout

CFG = PlannerConfig()
ROBOT = RobotDescription()
FOOTPRINT = Footprint(length_m=0.4, width_m=0.4)


def room(extra_walls=()) -> Costmap:
    occ = np.zeros((100, 120), dtype=np.int8)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 100
    occ[:70, 60] = 100  # a wall to go around
    for rows, cols in extra_walls:
        occ[rows, cols] = 100
    geo = GridGeometry(0.05, 0.0, 0.0, *occ.shape)
    return GlobalCostmap(
        occ,
        geo,
        footprint=FOOTPRINT,
        occupied_threshold=65,
        obstacle_range_m=2.5,
        raytrace_range_m=3.0,
        inflation_radius_m=0.55,
        cost_scaling_factor=10.0,
    ).costmap()


def navigator() -> Navigator:
    controller = Controller(
        CFG.controller, ROBOT.limits, FOOTPRINT, inflation_for(FOOTPRINT, 0.55, 10.0)
    )
    planner = GlobalPlanner(CFG.global_planner)
    return Navigator(CFG, planner, controller, ROBOT.limits)


def run(nav, costmap, pose, cycles=2000, local=None):
    dt = 1.0 / CFG.controller.frequency_hz
    velocity, steps = Velocity(), []
    for k in range(cycles):
        step = nav.tick(k * dt, Pose2D(*pose), velocity, costmap, local or costmap)
        steps.append(step)
        velocity = step.command
        u = np.array([[velocity.vx, velocity.vy, velocity.wz]])
        pose = rollout(Pose2D(*pose), u, np.array([dt]))[0, 0]
        if step.status.state in (NavState.SUCCEEDED, NavState.FAILED):
            break
    return pose, steps


def test_goes_around_the_wall_and_arrives_facing_the_goal_yaw():
    cm = room()
    nav = navigator()
    goal = Pose2D(4.5, 1.0, math.radians(-90))
    nav.start(goal, 0.0)
    pose, steps = run(nav, cm, np.array([1.0, 1.0, 0.0]))
    assert steps[-1].status.state is NavState.SUCCEEDED
    assert math.hypot(pose[0] - goal.x, pose[1] - goal.y) <= 0.05
    assert abs(wrap_angle(pose[2] - goal.yaw)) <= math.radians(3)
    plans = [s.plan for s in steps if s.plan is not None]
    assert len(plans) >= 2, "replans at 1 Hz"
    first = steps[0].status
    assert first.distance_remaining_m > 6.0 and first.eta_s > 6.0 / 0.7


def test_unreachable_goal_fails_with_the_planner_reason_after_retries():
    walls = [(slice(20, 41), 90), (slice(20, 41), 110), (20, slice(90, 111))]
    walls.append((40, slice(90, 111)))
    cm = room(walls)
    nav = navigator()
    nav.start(Pose2D(5.0, 1.5, 0.0), 0.0)
    _, steps = run(nav, cm, np.array([1.0, 1.0, 0.0]))
    status = steps[-1].status
    assert status.state is NavState.FAILED
    assert status.error_code == "NoValidPathCouldBeFound"
    assert "after 3 recoveries" in status.reason
    assert status.recoveries == CFG.recovery.max_retries
    assert any(s.clear_local_costmap for s in steps)


def test_boxed_in_robot_recovers_then_gives_up():
    cm = room()
    geo = cm.geometry
    local = np.zeros(geo.shape, dtype=np.uint8)
    r, c = (int(v) for v in geo.world_to_cell(1.0, 1.0))
    local[r - 5 : r + 6, c - 5] = local[r - 5 : r + 6, c + 5] = LETHAL
    local[r - 5, c - 5 : c + 6] = local[r + 5, c - 5 : c + 6] = LETHAL
    nav = navigator()
    nav.start(Pose2D(2.0, 3.0, 0.0), 0.0)
    inflated = inflate(local, 0.05, inflation_for(FOOTPRINT, 0.55, 10.0))
    _, steps = run(nav, cm, np.array([1.0, 1.0, 0.0]), local=Costmap(inflated, geo))
    status = steps[-1].status
    assert status.state is NavState.FAILED
    assert status.error_code in ("NoValidTrajectory", "NoProgress")
    assert {s.status.state for s in steps} >= {NavState.RECOVERING}


def test_cancel_stops_the_robot_within_acceleration_limits():
    cm = room()
    nav = navigator()
    nav.start(Pose2D(4.5, 1.0, 0.0), 0.0)
    pose, steps = run(nav, cm, np.array([1.0, 1.0, 0.0]), cycles=40)
    assert nav.cancel().state is NavState.CANCELLED
    velocity = steps[-1].command
    dt = 1.0 / CFG.controller.frequency_hz
    for k in range(20):
        step = nav.tick(10.0 + k * dt, Pose2D(*pose), velocity, cm, cm)
        assert abs(step.command.vx - velocity.vx) <= ROBOT.limits.acc_lim_x * dt + 1e-9
        velocity = step.command
    assert (velocity.vx, velocity.vy, velocity.wz) == (0.0, 0.0, 0.0)
    assert step.status.reason == "cancelled by request"


def test_time_without_ticks_is_not_counted_as_no_progress():
    """The node skips ticks while it has no pose (and holds the base): a robot
    held for longer than the controller's patience has not stalled. Without
    the gap rule the first tick after a 5 s hold would end in NoProgress."""
    nav = navigator()
    costmap = room()
    pose = Pose2D(1.0, 1.0, 0.0)
    nav.start(Pose2D(4.5, 1.0, 0.0), 0.0)
    dt = 1.0 / CFG.controller.frequency_hz
    nav.tick(0.0, pose, Velocity(), costmap, costmap)
    step = nav.tick(dt, pose, Velocity(), costmap, costmap)
    assert step.status.state is NavState.FOLLOWING
    held_s = 2.5 * CFG.recovery.controller_patience_s
    step = nav.tick(dt + held_s, pose, Velocity(), costmap, costmap)
    assert step.status.state is NavState.FOLLOWING, step.status
    # Standing still while ticked for longer than the patience still is.
    t, k = dt + held_s, 0
    while step.status.state is NavState.FOLLOWING and k < 200:
        k += 1
        step = nav.tick(t + k * dt, pose, Velocity(), costmap, costmap)
    assert step.status.state is NavState.RECOVERING
    assert step.status.error_code == "NoProgress"
    assert k * dt > CFG.recovery.controller_patience_s
