"""The local controller, closed loop with a perfect holonomic kinematic model.

The model integrates each body-frame command exactly over one controller period
(the same SE(2) arc the controller's rollouts use), so any error left at the goal
is the controller's own.
"""

import math

import numpy as np
import pytest

from mecanav.robot import RobotDescription
from mecanav.se2 import Pose2, Twist2, wrap_angle
from services.planner.config import ControllerConfig, PlannerConfig
from services.planner.core import (
    LETHAL,
    Controller,
    ControlStatus,
    Costmap,
    Footprint,
    GridGeometry,
    InvalidInput,
    LocalCostmap,
    Scan,
    inflate,
)
from services.planner.core.inflation import Inflation
from services.planner.core.path import densify, with_headings
from services.planner.core.rollout import (
    clear_rollouts,
    collides,
    footprint_costs,
    rollout,
)

ROBOT = RobotDescription()
LIMITS = ROBOT.limits
FOOTPRINT = Footprint(length_m=0.4, width_m=0.4)
SEED = Inflation(
    inscribed_radius_m=0.2, inflation_radius_m=0.55, cost_scaling_factor=10
)


def empty_costmap() -> Costmap:
    geo = GridGeometry(0.05, -3.0, -3.0, 140, 180)
    return Costmap(cost=np.zeros(geo.shape, dtype=np.uint8), geometry=geo)


def straight_plan(start, goal: Pose2) -> np.ndarray:
    points = np.array([[start[0], start[1]], [goal.x, goal.y]])
    return with_headings(densify(points, 0.05), goal.yaw)


def step(pose: np.ndarray, command: Twist2, dt: float) -> np.ndarray:
    u = np.array([[command.vx, command.vy, command.wz]])
    return rollout(Pose2(*pose), u, np.array([dt]))[0, 0]


def drive(controller, pose, costmap_for, cycles=600):
    """Run the loop; return the poses, commands and statuses of every cycle."""
    velocity = Twist2()
    poses, commands, statuses = [pose], [], []
    for _ in range(cycles):
        result = controller.compute(Pose2(*pose), velocity, costmap_for(pose))
        velocity = result.command
        commands.append([velocity.vx, velocity.vy, velocity.wz])
        statuses.append(result.status)
        pose = step(pose, velocity, controller.dt_s)
        poses.append(pose)
        if result.status is ControlStatus.ARRIVED:
            break
    return np.array(poses), np.array(commands), statuses


@pytest.mark.parametrize(
    "goal",
    [Pose2(3.0, 1.0, math.radians(120)), Pose2(-1.5, 2.0, math.radians(-170))],
)
def test_reaches_goal_within_5cm_and_3deg_and_stays(goal):
    cfg = ControllerConfig()
    controller = Controller(cfg, LIMITS, FOOTPRINT, SEED)
    controller.set_plan(straight_plan((0.0, 0.0), goal))
    cm = empty_costmap()
    poses, commands, statuses = drive(controller, np.zeros(3), lambda p: cm)
    assert statuses[-1] is ControlStatus.ARRIVED
    final = poses[-1]
    assert math.hypot(final[0] - goal.x, final[1] - goal.y) <= 0.05
    assert abs(wrap_angle(final[2] - goal.yaw)) <= math.radians(3.0)
    # Arrived means still: further cycles keep commanding zero.
    velocity = Twist2()
    for _ in range(20):
        result = controller.compute(Pose2(*final), velocity, cm)
        assert result.status is ControlStatus.ARRIVED
        assert (result.command.vx, result.command.vy, result.command.wz) == (0, 0, 0)


def test_never_exceeds_velocity_or_acceleration_limits():
    controller = Controller(ControllerConfig(), LIMITS, FOOTPRINT, SEED)
    goal = Pose2(3.0, 1.0, math.radians(120))
    controller.set_plan(straight_plan((0.0, 0.0), goal))
    cm = empty_costmap()
    _, commands, _ = drive(controller, np.zeros(3), lambda p: cm)
    vmax = np.array([LIMITS.max_vel_x, LIMITS.max_vel_y, LIMITS.max_vel_theta])
    amax = np.array([LIMITS.acc_lim_x, LIMITS.acc_lim_y, LIMITS.acc_lim_theta])
    assert (np.abs(commands) <= vmax + 1e-12).all()
    accel = np.abs(np.diff(np.vstack((np.zeros(3), commands)), axis=0))
    accel /= controller.dt_s
    assert (accel <= amax + 1e-9).all()
    assert np.abs(commands[:, :2]).max() == pytest.approx(0.7)  # it does hurry


def test_no_oscillation_at_the_goal():
    """Inside the last 0.3 m the distance only shrinks; once rotating in place
    the robot never translates again and its yaw error never changes sign."""
    controller = Controller(ControllerConfig(), LIMITS, FOOTPRINT, SEED)
    goal = Pose2(2.0, -1.0, math.radians(-100))
    controller.set_plan(straight_plan((0.0, 0.0), goal))
    cm = empty_costmap()
    poses, commands, statuses = drive(controller, np.zeros(3), lambda p: cm)
    dist = np.hypot(poses[:, 0] - goal.x, poses[:, 1] - goal.y)
    near = int(np.argmax(dist <= 0.3))
    assert (np.diff(dist[near:]) <= 1e-12).all()
    rotating = [i for i, s in enumerate(statuses) if s is ControlStatus.ROTATING]
    if rotating:
        first = rotating[0]
        assert (commands[first:, :2] == 0).all()
        err = wrap_angle(goal.yaw - poses[first:, 2])
        assert (np.sign(err[np.abs(err) > math.radians(3)]) == np.sign(err[0])).all()


def test_rotates_in_place_when_only_the_heading_is_wrong():
    controller = Controller(ControllerConfig(), LIMITS, FOOTPRINT, SEED)
    goal = Pose2(0.0, 0.0, math.radians(90))
    controller.set_plan(straight_plan((0.0, 0.0), goal))
    cm = empty_costmap()
    poses, commands, statuses = drive(controller, np.zeros(3), lambda p: cm)
    assert statuses[-1] is ControlStatus.ARRIVED
    assert (commands[:, :2] == 0).all()
    assert abs(wrap_angle(poses[-1, 2] - goal.yaw)) <= math.radians(3)
    assert np.hypot(poses[:, 0], poses[:, 1]).max() == 0.0


def box_scan(laser: Pose2, box, n: int = 360, range_max=8.0) -> Scan:
    """Ranges from ``laser`` to an axis-aligned box (x0, y0, x1, y1): slab method."""
    angles = np.linspace(-math.pi, math.pi, n, endpoint=False)
    dx, dy = np.cos(angles + laser.yaw), np.sin(angles + laser.yaw)
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.stack(((box[0] - laser.x) / dx, (box[2] - laser.x) / dx))
        ty = np.stack(((box[1] - laser.y) / dy, (box[3] - laser.y) / dy))
    t_near = np.maximum(np.nanmin(tx, 0), np.nanmin(ty, 0))
    t_far = np.minimum(np.nanmax(tx, 0), np.nanmax(ty, 0))
    hit = (t_near <= t_far) & (t_near > 0)
    ranges = np.where(hit, t_near, np.inf)
    return Scan(ranges_m=ranges, angles_rad=angles, range_min_m=0.13, range_max_m=8.0)


def laser_pose(pose: np.ndarray) -> Pose2:
    m = ROBOT.laser
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return Pose2(
        pose[0] + c * m.x - s * m.y, pose[1] + s * m.x + c * m.y, pose[2] + m.yaw
    )


def footprint_hits_box(pose: np.ndarray, box) -> bool:
    outline = FOOTPRINT.perimeter(spacing_m=0.01)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    x = pose[0] + c * outline[:, 0] - s * outline[:, 1]
    y = pose[1] + s * outline[:, 0] + c * outline[:, 1]
    inside = (x >= box[0]) & (x <= box[2]) & (y >= box[1]) & (y <= box[3])
    return bool(inside.any())


def test_avoids_an_obstacle_missing_from_the_global_map():
    """The plan runs straight through a 0.3 m box that only the laser sees."""
    cfg = PlannerConfig()
    box = (1.85, -0.15, 2.15, 0.15)
    local = LocalCostmap(
        width_m=cfg.local_costmap.width_m,
        height_m=cfg.local_costmap.height_m,
        resolution_m=0.05,
        footprint=FOOTPRINT,
        obstacle_range_m=2.5,
        raytrace_range_m=3.0,
        inflation_radius_m=0.55,
        cost_scaling_factor=10.0,
    )

    def sense(pose):
        local.update_pose(Pose2(*pose))
        laser = laser_pose(pose)
        local.update_scan(box_scan(laser, box), laser)
        return local.costmap()

    controller = Controller(cfg.controller, LIMITS, FOOTPRINT, SEED)
    goal = Pose2(4.0, 0.0, 0.0)
    controller.set_plan(straight_plan((0.0, 0.0), goal))
    poses, _, statuses = drive(controller, np.zeros(3), sense, cycles=800)
    assert statuses[-1] is ControlStatus.ARRIVED
    assert not any(footprint_hits_box(p, box) for p in poses)
    assert math.hypot(poses[-1, 0] - goal.x, poses[-1, 1] - goal.y) <= 0.05


def test_chosen_rollouts_never_enter_lethal_cells():
    rng = np.random.default_rng(0)
    geo = GridGeometry(0.05, -3.0, -3.0, 120, 120)
    base = np.zeros(geo.shape, dtype=np.uint8)
    base[rng.integers(0, 120, 60), rng.integers(0, 120, 60)] = LETHAL
    base[50:70, 50:70] = 0  # the robot starts clear
    cm = Costmap(cost=inflate(base, 0.05, SEED), geometry=geo)
    cfg = ControllerConfig()
    controller = Controller(cfg, LIMITS, FOOTPRINT, SEED)
    controller.set_plan(straight_plan((0.0, 0.0), Pose2(2.5, 2.0, 0.0)))
    times = np.linspace(cfg.sim_time_s / cfg.sim_steps, cfg.sim_time_s, cfg.sim_steps)
    outline = FOOTPRINT.perimeter(spacing_m=0.1)
    pose, velocity = np.zeros(3), Twist2()
    for _ in range(200):
        result = controller.compute(Pose2(*pose), velocity, cm)
        if result.status in (ControlStatus.ARRIVED, ControlStatus.NO_VALID_TRAJECTORY):
            break
        u = np.array([[result.command.vx, result.command.vy, result.command.wz]])
        traj = rollout(Pose2(*pose), u, times)
        assert not (footprint_costs(cm, traj, outline) == LETHAL).any()
        velocity = result.command
        pose = step(pose, velocity, controller.dt_s)


def test_boxed_in_robot_reports_no_valid_trajectory():
    geo = GridGeometry(0.05, -1.0, -1.0, 40, 40)
    base = np.zeros(geo.shape, dtype=np.uint8)
    # Walls 5 cm beyond the footprint's sides: too close to turn the corners
    # (circumscribed radius 0.28 m) or to drive for a rollout's length.
    base[15:26, 15] = base[15:26, 25] = base[15, 15:26] = base[25, 15:26] = LETHAL
    cm = Costmap(cost=inflate(base, 0.05, SEED), geometry=geo)
    controller = Controller(ControllerConfig(), LIMITS, FOOTPRINT, SEED)
    controller.set_plan(straight_plan((0.0, 0.0), Pose2(0.8, 0.0, 0.0)))
    result = controller.compute(Pose2(0.0, 0.0, 0.0), Twist2(), cm)
    assert result.status is ControlStatus.NO_VALID_TRAJECTORY
    assert (result.command.vx, result.command.vy, result.command.wz) == (0, 0, 0)


def test_compute_without_a_plan_is_rejected():
    controller = Controller(ControllerConfig(), LIMITS, FOOTPRINT, SEED)
    with pytest.raises(InvalidInput, match="set_plan"):
        controller.compute(Pose2(0, 0), Twist2(), empty_costmap())


def test_per_goal_tolerances_replace_the_configured_ones():
    controller = Controller(ControllerConfig(), LIMITS, FOOTPRINT, SEED)
    controller.set_plan(straight_plan((0.0, 0.0), Pose2(0.0, 0.0, 0.0)))
    here = Pose2(0.0, 0.0, math.radians(20))
    cm = empty_costmap()
    assert controller.compute(here, Twist2(), cm).status is ControlStatus.ROTATING
    controller.set_tolerances(xy_m=0.1, yaw_rad=math.radians(30))
    assert controller.compute(here, Twist2(), cm).status is ControlStatus.ARRIVED
    with pytest.raises(InvalidInput, match="yaw goal tolerance must be > 0"):
        controller.set_tolerances(yaw_rad=0.0)


def wall_costmap(x_m: float) -> Costmap:
    """A wall along x = ``x_m`` (one cell thick) across an empty map, inflated."""
    geo = GridGeometry(0.05, -3.0, -3.0, 120, 120)
    base = np.zeros(geo.shape, dtype=np.uint8)
    base[:, int((x_m - geo.origin_x_m) / geo.resolution_m)] = LETHAL
    return Costmap(cost=inflate(base, 0.05, SEED), geometry=geo)


def test_a_goal_just_short_of_a_wall_is_approached_and_reached():
    """The final approach brakes into the goal, 12 cm from the wall: held for
    the whole horizon its first command would run into the wall, so it is
    checked along the braking path the control law will drive."""
    cm = wall_costmap(0.5)  # the wall's cell spans x 0.50..0.55
    goal = Pose2(0.18, 0.0, math.radians(30))  # the body's front at 0.38
    controller = Controller(ControllerConfig(), LIMITS, FOOTPRINT, SEED)
    controller.set_plan(straight_plan((-0.1, 0.0), goal))
    poses, _, statuses = drive(controller, np.array([-0.1, 0.0, 0.0]), lambda p: cm)
    assert statuses[-1] is ControlStatus.ARRIVED, statuses[-5:]
    assert ControlStatus.NO_VALID_TRAJECTORY not in statuses
    assert np.hypot(*(poses[-1, :2] - [goal.x, goal.y])) <= 0.05
    outline = FOOTPRINT.perimeter(spacing_m=0.025)
    assert not (footprint_costs(cm, poses[None], outline) == LETHAL).any()


MARGIN = Footprint(length_m=0.5, width_m=0.5)


def test_a_robot_inside_its_margin_moves_out_instead_of_freezing():
    """A scan marked a wall 4 cm inside the kept-clear margin (0.25 m half
    width) but clear of the body (0.2 m): the controller backs away along
    the plan rather than report that no trajectory is valid."""
    cm = wall_costmap(0.22)  # cell spans 0.20..0.25: the body's front 0.2
    start = np.array([-0.02, 0.0, 0.0])
    goal = Pose2(-1.5, 0.0, 0.0)
    frozen = Controller(ControllerConfig(), LIMITS, MARGIN, SEED)
    frozen.set_plan(straight_plan(start[:2], goal))
    assert (
        frozen.compute(Pose2(*start), Twist2(), cm).status
        is ControlStatus.NO_VALID_TRAJECTORY
    )
    controller = Controller(ControllerConfig(), LIMITS, MARGIN, SEED, body=FOOTPRINT)
    controller.set_plan(straight_plan(start[:2], goal))
    poses, _, statuses = drive(controller, start, lambda p: cm, cycles=40)
    assert ControlStatus.NO_VALID_TRAJECTORY not in statuses
    assert poses[-1, 0] < start[0] - 0.3


def test_the_way_out_of_the_margin_never_presses_the_body_further_in():
    """A plan straight through a thin wall the body already touches: leaving
    the margin by passing through the wall is refused; backing off is not."""
    cm = wall_costmap(0.2)  # cell spans 0.20..0.25, the body's front at 0.21
    start = np.array([0.01, 0.0, 0.0])
    controller = Controller(ControllerConfig(), LIMITS, MARGIN, SEED, body=FOOTPRINT)
    controller.set_plan(straight_plan(start[:2], Pose2(1.5, 0.0, 0.0)))
    through = np.array([[0.7, 0.0, 0.0]])
    back = np.array([[-0.3, 0.0, 0.0]])
    assert controller.collides(Pose2(*start), through, cm)[0]
    assert not controller.collides(Pose2(*start), back, cm)[0]
    poses, _, _ = drive(controller, start, lambda p: cm, cycles=40)
    assert (poses[:, 0] <= start[0] + 1e-9).all()


@pytest.mark.parametrize("seed", range(6))
def test_pruned_rollout_check_gives_the_full_checks_verdicts(seed):
    """clear_rollouts skips outline checks of rollouts already out; its
    verdicts must be exactly those of checking every pose."""
    rng = np.random.default_rng(seed)
    geo = GridGeometry(0.05, -3.0, -3.0, 120, 120)
    base = np.zeros(geo.shape, dtype=np.uint8)
    for r, c in rng.integers(0, 120, size=(25, 2)):
        base[r : r + rng.integers(1, 6), c : c + rng.integers(1, 6)] = LETHAL
    base[rng.random(geo.shape) < 0.002] = 255  # scattered unknown cells
    base[45:75, 45:75] = 0  # room to start in
    cm = Costmap(cost=inflate(base, 0.05, SEED), geometry=geo)
    outline = FOOTPRINT.perimeter(spacing_m=0.025)
    commands = rng.uniform([-0.7, -0.7, -2.0], [0.7, 0.7, 2.0], size=(300, 3))
    start = Pose2(*rng.uniform([-0.2, -0.2, -math.pi], [0.2, 0.2, math.pi]))
    poses = rollout(start, commands, np.linspace(0.05, 1.5, 30))
    full = ~collides(cm, poses, outline, clear_below=80).any(axis=1)
    pruned = clear_rollouts(cm, poses, outline, clear_below=80)
    assert 0 < full.sum() < len(full)  # both verdicts occur
    np.testing.assert_array_equal(pruned, full)
