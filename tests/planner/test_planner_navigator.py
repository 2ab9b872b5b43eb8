"""Navigate-to-pose, closed loop with a perfect kinematic model and perfect sensing
(the local costmap is the global one)."""

import math

import numpy as np

from mecanav.robot import RobotDescription
from mecanav.se2 import Pose2, Twist2, wrap_angle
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
    Plan,
    inflate,
    inflation_for,
)
from services.planner.core.rollout import rollout

CFG = PlannerConfig()
ROBOT = RobotDescription()
FOOTPRINT = Footprint(length_m=0.4, width_m=0.4)


def inflated(occ: np.ndarray) -> Costmap:
    """The global costmap (seed inflation) of an occupancy grid at 5 cm."""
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


def room(extra_walls=()) -> Costmap:
    occ = np.zeros((100, 120), dtype=np.int8)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 100
    occ[:70, 60] = 100  # a wall to go around
    for rows, cols in extra_walls:
        occ[rows, cols] = 100
    return inflated(occ)


def navigator() -> Navigator:
    controller = Controller(
        CFG.controller, ROBOT.limits, FOOTPRINT, inflation_for(FOOTPRINT, 0.55, 10.0)
    )
    planner = GlobalPlanner(CFG.global_planner)
    return Navigator(CFG, planner, controller, ROBOT.limits)


def run(nav, costmap, pose, cycles=2000, local=None):
    dt = 1.0 / CFG.controller.frequency_hz
    velocity, steps = Twist2(), []
    for k in range(cycles):
        step = nav.tick(k * dt, Pose2(*pose), velocity, costmap, local or costmap)
        steps.append(step)
        velocity = step.command
        u = np.array([[velocity.vx, velocity.vy, velocity.wz]])
        pose = rollout(Pose2(*pose), u, np.array([dt]))[0, 0]
        if step.status.state in (NavState.SUCCEEDED, NavState.FAILED):
            break
    return pose, steps


def test_goes_around_the_wall_and_arrives_facing_the_goal_yaw():
    cm = room()
    nav = navigator()
    goal = Pose2(4.5, 1.0, math.radians(-90))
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
    nav.start(Pose2(5.0, 1.5, 0.0), 0.0)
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
    nav.start(Pose2(2.0, 3.0, 0.0), 0.0)
    inflated = inflate(local, 0.05, inflation_for(FOOTPRINT, 0.55, 10.0))
    _, steps = run(nav, cm, np.array([1.0, 1.0, 0.0]), local=Costmap(inflated, geo))
    status = steps[-1].status
    assert status.state is NavState.FAILED
    assert status.error_code in ("NoValidTrajectory", "NoProgress")
    assert {s.status.state for s in steps} >= {NavState.RECOVERING}


def test_a_recovery_that_cannot_move_waits_for_the_way_to_clear():
    """Boxed in for 4 s (a person standing beside the robot, say): the
    recoveries it cannot run safely hold the robot still for their time
    rather than being skipped, so the goal is reached once the box is gone
    instead of failing within a second."""
    cm = room()
    geo = cm.geometry
    box = np.zeros(geo.shape, dtype=np.uint8)
    r, c = (int(v) for v in geo.world_to_cell(1.0, 1.0))
    box[r - 5 : r + 6, c - 5] = box[r - 5 : r + 6, c + 5] = LETHAL
    box[r - 5, c - 5 : c + 6] = box[r + 5, c - 5 : c + 6] = LETHAL
    boxed = Costmap(inflate(box, 0.05, inflation_for(FOOTPRINT, 0.55, 10.0)), geo)
    nav = navigator()
    goal = Pose2(2.0, 1.0, 0.0)
    nav.start(goal, 0.0)
    dt = 1.0 / CFG.controller.frequency_hz
    pose, velocity, steps = np.array([1.0, 1.0, 0.0]), Twist2(), []
    for k in range(1200):
        local = boxed if k * dt < 4.0 else cm
        step = nav.tick(k * dt, Pose2(*pose), velocity, cm, local)
        steps.append(step)
        velocity = step.command
        u = np.array([[velocity.vx, velocity.vy, velocity.wz]])
        pose = rollout(Pose2(*pose), u, np.array([dt]))[0, 0]
        if step.status.state in (NavState.SUCCEEDED, NavState.FAILED):
            break
    assert steps[-1].status.state is NavState.SUCCEEDED, steps[-1].status
    assert steps[-1].status.recoveries >= 1
    assert math.hypot(pose[0] - goal.x, pose[1] - goal.y) <= 0.05


def test_cancel_stops_the_robot_within_acceleration_limits():
    cm = room()
    nav = navigator()
    nav.start(Pose2(4.5, 1.0, 0.0), 0.0)
    pose, steps = run(nav, cm, np.array([1.0, 1.0, 0.0]), cycles=40)
    assert nav.cancel().state is NavState.CANCELLED
    velocity = steps[-1].command
    dt = 1.0 / CFG.controller.frequency_hz
    for k in range(20):
        step = nav.tick(10.0 + k * dt, Pose2(*pose), velocity, cm, cm)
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
    pose = Pose2(1.0, 1.0, 0.0)
    nav.start(Pose2(4.5, 1.0, 0.0), 0.0)
    dt = 1.0 / CFG.controller.frequency_hz
    nav.tick(0.0, pose, Twist2(), costmap, costmap)
    step = nav.tick(dt, pose, Twist2(), costmap, costmap)
    assert step.status.state is NavState.FOLLOWING
    held_s = 2.5 * CFG.recovery.controller_patience_s
    step = nav.tick(dt + held_s, pose, Twist2(), costmap, costmap)
    assert step.status.state is NavState.FOLLOWING, step.status
    # Standing still while ticked for longer than the patience still is.
    t, k = dt + held_s, 0
    while step.status.state is NavState.FOLLOWING and k < 200:
        k += 1
        step = nav.tick(t + k * dt, pose, Twist2(), costmap, costmap)
    assert step.status.state is NavState.RECOVERING
    assert step.status.error_code == "NoProgress"
    assert k * dt > CFG.recovery.controller_patience_s


class TwoWaysRound:
    """The real planner, made to go round a pillar at (3, 2.5) by the left
    ("L") or the right ("R") in the order of ``sides`` (the last one repeats)
    until it is there,
    as replans do when the robot's position tips the balance between two
    near-equal ways. ``via_m``: how far beside the pillar each side passes."""

    def __init__(self, sides: str, via_m: dict[str, float]) -> None:
        self.planner = GlobalPlanner(CFG.global_planner)
        self.sides = list(sides)
        self.via_m = via_m
        self.calls = []

    def path_cost(self, costmap, poses) -> float:
        return self.planner.path_cost(costmap, poses)

    def plan(self, costmap, start, goal):
        side = self.sides.pop(0) if len(self.sides) > 1 else self.sides[0]
        self.calls.append(side)
        offset = self.via_m[side] if side == "L" else -self.via_m[side]
        via = Pose2(3.0, 2.5 + offset, 0.0)
        if start.x >= via.x - 0.3:  # at the pillar already: straight on
            return self.planner.plan(costmap, start, goal)
        first = self.planner.plan(costmap, start, via)
        second = self.planner.plan(costmap, via, goal)
        poses = np.vstack((first.poses, second.poses[1:]))
        return Plan(poses=poses, cost=first.cost + second.cost, length_m=0.0)


def pillar_room() -> Costmap:
    occ = np.zeros((100, 120), dtype=np.int8)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 100
    occ[48:53, 58:63] = 100  # a pillar round (3.0, 2.5)
    return inflated(occ)


def adopted_plans(sides: str, via_m: dict[str, float]):
    nav = navigator()
    ways = TwoWaysRound(sides, via_m)
    nav.planner = ways
    nav.start(Pose2(5.0, 2.5, 0.0), 0.0)
    _, steps = run(nav, pillar_room(), np.array([1.0, 2.5, 0.0]))
    assert steps[-1].status.state is NavState.SUCCEEDED
    return ways.calls, [s.plan.poses for s in steps if s.plan is not None]


def test_an_equally_good_replan_round_the_other_side_does_not_replace_the_plan():
    calls, adopted = adopted_plans("LRLRLRLRLRLR", {"L": 0.8, "R": 0.8})
    assert len(calls) >= 3 and "R" in calls
    assert len(adopted) == 1  # every replan round the other side was dropped
    assert (adopted[0][:, 1] >= 2.5 - 1e-9).all()


def test_a_clearly_cheaper_replan_replaces_the_plan():
    # A wide detour by the left first, then a close one by the right.
    calls, adopted = adopted_plans("LR", {"L": 1.8, "R": 0.8})
    assert calls[:2] == ["L", "R"]
    assert len(adopted) >= 2
    assert (adopted[0][:, 1] >= 2.5 - 1e-9).all()
    assert (adopted[1][:, 1] < 2.5 - 0.5).any()
