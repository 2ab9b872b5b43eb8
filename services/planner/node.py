"""The planner node: map, scans and goals in; cmd_vel, plan, costmaps and status out."""

from __future__ import annotations

import logging
import math
import time
import uuid
from logging import DEBUG, WARNING

import numpy as np

from mecanav.deskew import ScanIntake, mid_revolution_ns
from mecanav.runtime import (
    Call,
    ExtrapolationError,
    Node,
    Sample,
    Tick,
    TransformError,
)
from mecanav.runtime.tf import to_transform
from mecanav.se2 import Pose2, Twist2
from schemas import (
    CancelRequest,
    CancelResponse,
    Diagnostics,
    LaserScan,
    NavigateToPoseRequest,
    NavigateToPoseResponse,
    OccupancyGrid,
    PoseStamped,
)
from services.planner import wire
from services.planner.background import BackgroundPlanner
from services.planner.core import (
    CollisionMonitor,
    Controller,
    Costmap,
    Footprint,
    GlobalCostmap,
    GlobalPlanner,
    InvalidInput,
    LocalCostmap,
    Navigator,
    NavState,
    NavStep,
    SafetyAction,
    Scan,
    inflation_for,
)
from services.planner.core.navigator import TERMINAL
from services.planner.core.trust import LocalizationGate, Trust

log = logging.getLogger(__name__)


def run(config, node: Node) -> None:
    """Plan and drive to goals until the node stops."""
    planner = Planner(config, node)
    keys = node.keys
    period_s = 1.0 / config.planner.controller.frequency_hz
    for event in node.inputs(
        keys.map,
        keys.scan,
        keys.goal,
        keys.navigate,
        keys.cancel,
        tick_s=period_s,
    ):
        match event:
            case Sample(message=OccupancyGrid() as grid):
                planner.on_map(grid)
            case Sample(message=LaserScan() as scan):
                planner.on_scan(scan)
            case Sample(message=PoseStamped() as goal):
                planner.on_goal(goal, node.clock.now_ns())
            case Call(request=NavigateToPoseRequest() as request):
                event.reply(planner.on_navigate(request, node.clock.now_ns()))
            case Call(request=CancelRequest() as request):
                event.reply(planner.on_cancel(request, node.clock.now_ns()))
            case Tick():
                # The clock's time, not the tick's: a loop that fell behind
                # must not steer by where the robot was when the tick was due.
                planner.on_tick(node.clock.now_ns())
    planner.background.close()


MAX_XY_TOLERANCE_M = 10.0  # beyond, any goal is "reached" where the robot is


def goal_problem(xy_tolerance_m: float, yaw_tolerance_rad: float) -> str | None:
    """Why a goal's tolerances mean no goal, or None: below 0 (0 means the
    configured one), or so wide that it is reached wherever the robot is.
    The goal's pose itself was checked at the node's door (``schemas.checks``:
    finite, a rotation, on any map)."""
    for name, value, most in (
        ("xy_tolerance_m", xy_tolerance_m, MAX_XY_TOLERANCE_M),
        ("yaw_tolerance_rad", yaw_tolerance_rad, math.pi),
    ):
        if not 0.0 <= value <= most:
            return (
                f"expected 0 <= {name} <= {most:g} (0: the configured one), got {value}"
            )
    return None


class Planner:
    """The node's state: costmaps, the navigator, and what it last published."""

    def __init__(self, config, node: Node) -> None:
        self.cfg = config.planner
        self.robot = config.robot
        self.node = node
        self.keys = node.keys
        self.tf = node.transforms(tolerance_s=self.cfg.transform_tolerance_s)
        self.intake = ScanIntake(
            self.robot.laser,
            self.cfg.deskew,
            "middle",
            self.cfg.odom_frame,
            self.cfg.robot_base_frame,
        )
        # The localizer may publish map -> odom only now and then.
        self.map_to_odom = node.latest(
            self.keys.tf(self.cfg.global_frame, self.cfg.odom_frame)
        )
        pad = 2.0 * self.cfg.costmap.footprint_padding_m
        self.footprint = Footprint(
            length_m=self.robot.footprint.length_m + pad,
            width_m=self.robot.footprint.width_m + pad,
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
        inflation = inflation_for(
            self.footprint, c.inflation_radius_m, c.cost_scaling_factor
        )
        controller = Controller(
            self.cfg.controller,
            self.robot.limits,
            self.controller_footprint(),
            inflation,
            body=self.footprint,
        )
        # The planning budget is compute time: the wall clock even in simulation.
        planner = GlobalPlanner(self.cfg.global_planner, clock=time.monotonic)
        self.background = BackgroundPlanner(planner)
        self.navigator = Navigator(
            self.cfg,
            self.background,
            controller,
            self.robot.limits,
        )
        self.monitor = CollisionMonitor(self.cfg.safety, self.footprint)
        self.safety_action = SafetyAction.CLEAR
        # Only the newest odometry matters (its twist): a holder, not the
        # inbox, where 50 Hz odometry would crowd out scans and calls.
        self.odom = node.latest(self.keys.odom)
        # The monitor checks each command against the newest scan, read from a
        # holder at that moment: through the inbox a loop running behind
        # (a new goal's first plan, a busy core) checked its burst of catch-up
        # commands against scans from before someone walked up (soak contacts).
        self.newest_scan = node.latest(self.keys.scan)
        self.localization = node.latest(self.keys.localization)
        self.gate = LocalizationGate(self.cfg.localization)
        self.holding = ""  # why a running goal holds still, or ""
        self.monitored_ns = -1
        self.poseless_ticks = 0
        self._observed: tuple[int, Scan] | None = None
        self.goal_id = ""
        self.was_active = False
        self.last_status = None
        self.next_status_ns = 0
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

    # -- inputs -------------------------------------------------------------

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
        costmap = self.global_costmap.costmap()
        self.publish_costmap(self.keys.costmap, costmap, grid.stamp_ns)

    @property
    def velocity(self) -> Twist2:
        """The base's body velocity from the newest odometry (zero before any)."""
        odom = self.odom.value
        if odom is None:
            return Twist2()
        twist = odom.twist.twist
        return Twist2(twist.linear.x, twist.linear.y, twist.angular.z)

    def on_scan(self, scan: LaserScan) -> None:
        taken_ns = mid_revolution_ns(scan)
        robot = self.pose(taken_ns)
        if robot is None:
            return
        laser = self.laser_pose(robot)
        observation = self.observation(scan)
        self.local.update_pose(robot)
        self.local.update_scan(observation, laser)
        if self.global_costmap is not None:
            self.global_costmap.update_scan(observation, laser)

    def on_goal(self, goal: PoseStamped, now_ns: int) -> None:
        """A goal on the ``goal`` topic: the checks of ``nav/navigate``, with
        a refusal logged, as there is no one to reply to."""
        reply = self.on_navigate(NavigateToPoseRequest(goal=goal), now_ns)
        if not reply.ok:
            log.warning("goal refused (%s): %s", reply.error_code, reply.error)

    def untrusted(self) -> str | None:
        """Why the robot's pose must not be acted on now, or None."""
        msg = self.localization.value
        if msg is None:
            return self.gate.refusal(None, "", math.inf)
        return self.gate.refusal(msg.state, msg.message, self.localization.age_s())

    def on_navigate(self, request: NavigateToPoseRequest, now_ns: int):
        problem = goal_problem(request.xy_tolerance_m, request.yaw_tolerance_rad)
        if problem is not None:
            return NavigateToPoseResponse(ok=False, error_code="BadGoal", error=problem)
        if self.global_costmap is None:
            return NavigateToPoseResponse(
                ok=False, error_code="NoMap", error="no map received yet on map"
            )
        problem = self.untrusted()
        if problem is not None:
            return NavigateToPoseResponse(
                ok=False, error_code="NotLocalized", error=problem
            )
        goal = request.goal.pose.to_2d()
        costmap = self.global_costmap.costmap()
        cost = costmap.cost_at(np.array([goal.x]), np.array([goal.y]))[0]
        if cost >= 253:
            return NavigateToPoseResponse(
                ok=False,
                error_code="GoalOccupied",
                error=(
                    f"goal ({goal.x:.2f}, {goal.y:.2f}) m has cost {cost} "
                    "(lethal, inscribed, unknown or outside the map)"
                ),
            )
        goal_id = self.start(
            goal,
            now_ns,
            request.xy_tolerance_m or None,
            request.yaw_tolerance_rad or None,
        )
        return NavigateToPoseResponse(goal_id=goal_id)

    def on_cancel(self, request: CancelRequest, now_ns: int) -> CancelResponse:
        if request.goal_id and request.goal_id != self.goal_id:
            return CancelResponse(
                ok=False,
                error_code="UnknownGoal",
                error=(
                    f"goal {request.goal_id!r} is not the active one ({self.goal_id!r})"
                ),
            )
        self.navigator.cancel()
        self.finish(now_ns)
        return CancelResponse()

    def start(self, goal, now_ns: int, xy_tol=None, yaw_tol=None) -> str:
        self.goal_id = uuid.uuid4().hex[:12]
        self.navigator.start(
            Pose2(goal.x, goal.y, goal.yaw), now_ns / 1e9, xy_tol, yaw_tol
        )
        self.was_active = True
        self.gate.started(now_ns / 1e9)
        log.info(
            "goal %s: (%.2f, %.2f, %.1f°)",
            self.goal_id,
            goal.x,
            goal.y,
            math.degrees(goal.yaw),
        )
        self.publish_status(now_ns)
        return self.goal_id

    def on_tick(self, now_ns: int) -> None:
        robot = self.pose(now_ns)
        active = self.navigator.state not in TERMINAL
        self.note_pose(robot is not None, active, now_ns)
        if robot is None or self.global_costmap is None:
            if active:
                self.command(Twist2(), now_ns)
            return
        self.local.update_pose(robot)
        local = self.local.costmap()
        if active and not self.trusted(now_ns):
            active = False
        if active:
            step = self.navigator.tick(
                now_s=now_ns / 1e9,
                pose=robot,
                velocity=self.velocity,
                global_costmap=self.global_costmap.costmap(),
                local_costmap=local,
            )
            self.apply(step, now_ns)
        self.publish_periodic(now_ns, local)

    def trusted(self, now_ns: int) -> bool:
        """The localization gate for a running goal: True to drive on; else
        the robot holds still, or the goal ends as ``NotLocalized``."""
        msg = self.localization.value
        verdict = self.gate.verdict(
            msg.state if msg else None,
            msg.message if msg else "",
            self.localization.age_s(),
            now_ns / 1e9,
        )
        if verdict.trust is Trust.GO:
            if self.holding:
                log.info("localization converged again: driving on")
                self.holding = ""
                self.publish_status(now_ns)
            return True
        if verdict.trust is Trust.ABORT:
            self.holding = ""
            self.navigator.abort("NotLocalized", verdict.reason)
            self.command(Twist2(), now_ns)
            self.finish(now_ns)
            return False
        if not self.holding:
            log.warning("holding still: %s", verdict.reason)
            self.holding = verdict.reason
            self.publish_status(now_ns)
        self.command(Twist2(), now_ns)
        return False

    def note_pose(self, have_pose: bool, active: bool, now_ns: int) -> None:
        """Count ticks without a pose at their time while driving: odometry or
        the localizer is behind, and the robot holds still until it is back."""
        if have_pose:
            if self.poseless_ticks:
                log.info("robot pose back after %d ticks", self.poseless_ticks)
                self.poseless_ticks = 0
                self.publish_status(now_ns)
            return
        if not active:
            return
        self.poseless_ticks += 1
        if self.poseless_ticks == 1:
            log.warning(
                "behind: no robot pose at the clock's time (odometry or "
                "localization late); holding still"
            )
            self.publish_status(now_ns)

    # -- outputs ------------------------------------------------------------

    def apply(self, step: NavStep, now_ns: int) -> None:
        if step.clear_local_costmap:
            # move_base's clear_costmap_recovery: both costmaps forget what
            # scans marked (stale marks from a poor pose can block the goal).
            self.local.clear()
            if self.global_costmap is not None:
                self.global_costmap.clear_obstacles()
        if step.plan is not None:
            self.node.publish(
                self.keys.plan, wire.path(step.plan, now_ns, self.cfg.global_frame)
            )
        self.command(step.command, now_ns)
        if step.status.state in TERMINAL:
            self.finish(now_ns)
        elif step.status != self.last_status:
            self.publish_status(now_ns)

    def update_monitor(self) -> None:
        """Give the collision monitor the newest scan, if it has not had it."""
        scan = self.newest_scan.value
        if scan is None or scan.stamp_ns == self.monitored_ns:
            return
        self.monitored_ns = scan.stamp_ns
        m = self.robot.laser
        self.monitor.update(
            self.observation(scan),
            Pose2(m.x, m.y, m.yaw),
            self.odom_pose(mid_revolution_ns(scan)),
        )

    def command(self, velocity: Twist2, now_ns: int) -> None:
        """Publish ``velocity`` as cmd_vel after the collision monitor."""
        if self.cfg.safety.enabled:
            self.update_monitor()
            verdict = self.monitor.check(velocity, self.odom_pose())
            if verdict.action is not self.safety_action:
                # Slowing near furniture is routine (it flickers on and off
                # past a table many times a minute); a stop is worth a warning.
                level = WARNING if verdict.action is SafetyAction.STOP else DEBUG
                log.log(level, "collision monitor: %s", verdict.action.value)
                self.safety_action = verdict.action
            velocity = verdict.command
        self.node.publish(
            self.keys.cmd_vel, wire.twist(velocity, now_ns, self.cfg.robot_base_frame)
        )

    def finish(self, now_ns: int) -> None:
        """Publish the result once when a goal ends (and stop the base)."""
        if not self.was_active:
            return
        self.was_active = False
        self.holding = ""
        status = self.navigator.status()
        if status.state is NavState.CANCELLED:
            self.command(Twist2(), now_ns)
        error_m, error_yaw = 0.0, 0.0
        robot = self.pose(now_ns)
        goal = self.navigator.goal
        if robot is not None and goal is not None:
            error_m = math.hypot(goal.x - robot.x, goal.y - robot.y)
            error_yaw = math.remainder(goal.yaw - robot.yaw, 2.0 * math.pi)
        self.node.publish(
            self.keys.nav_result,
            wire.nav_result(
                status, self.goal_id, error_m, error_yaw, now_ns, self.cfg.global_frame
            ),
        )
        log.info("goal %s %s %s", self.goal_id, status.state.value, status.reason)
        self.publish_status(now_ns)

    def publish_status(self, now_ns: int) -> None:
        status = self.navigator.status()
        self.last_status = status
        self.next_status_ns = now_ns + int(1e9 / self.cfg.status_frequency_hz)
        self.node.publish(
            self.keys.nav_status,
            wire.nav_status(
                status, self.navigator.goal, self.goal_id, now_ns, self.cfg.global_frame
            ),
        )
        # The service's health (and the runtime's drop counters) for operators.
        if self.global_costmap is None:
            level, message = "warn", "no map yet"
        elif self.poseless_ticks:
            level = "warn"
            message = f"behind: no robot pose for {self.poseless_ticks} ticks"
        elif self.holding:
            level, message = "warn", f"holding still: {self.holding}"
        else:
            level, message = "ok", status.state.value
        self.node.publish(
            self.keys.status("planner"),
            Diagnostics(
                stamp_ns=now_ns,
                service="planner",
                level=level,
                message=message,
                values={"poseless_ticks": float(self.poseless_ticks)},
            ),
        )

    def publish_periodic(self, now_ns: int, local: Costmap) -> None:
        if now_ns >= self.next_status_ns:
            self.publish_status(now_ns)
        if now_ns >= self.next_local_ns:
            self.next_local_ns = now_ns + int(
                1e9 / self.cfg.local_costmap.publish_frequency_hz
            )
            self.publish_costmap(self.keys.local_costmap, local, now_ns)
        if now_ns >= self.next_global_ns and self.global_costmap is not None:
            self.next_global_ns = now_ns + int(
                1e9 / self.cfg.global_costmap.update_frequency_hz
            )
            self.publish_costmap(
                self.keys.costmap, self.global_costmap.costmap(), now_ns
            )

    def publish_costmap(self, topic, costmap: Costmap, now_ns: int) -> None:
        factor = self.cfg.display_downsample
        grid = wire.costmap_grid(costmap, factor, now_ns, self.cfg.global_frame)
        self.node.publish(topic, grid)

    # -- frames -------------------------------------------------------------

    def pose(self, stamp_ns: int) -> Pose2 | None:
        """The robot in the global frame at ``stamp_ns``, or None (logged).

        When the localizer's map -> odom is older than the lookup tolerance, its
        newest value is composed with odom -> base_link at ``stamp_ns``.
        """
        cfg = self.cfg
        try:
            t = self.tf.lookup(cfg.global_frame, cfg.robot_base_frame, stamp_ns)
        except ExtrapolationError as err:
            latest = self.map_to_odom.value
            if latest is None:
                log.debug("no robot pose: %s", err)
                return None
            try:
                odom_base = self.tf.lookup(
                    cfg.odom_frame, cfg.robot_base_frame, stamp_ns
                )
            except TransformError as err2:
                log.debug("no robot pose: %s", err2)
                return None
            t = to_transform(latest) @ odom_base
        except TransformError as err:
            log.debug("no robot pose: %s", err)
            return None
        return t.pose2()

    def odom_pose(self, stamp_ns: int | None = None) -> Pose2 | None:
        """The robot in the odometry frame at ``stamp_ns`` (default: the newest
        odometry), or None: what the collision monitor carries its points by."""
        if stamp_ns is None:
            odom = self.odom.value
            return None if odom is None else _planar(odom.pose.pose.to_2d())
        try:
            t = self.tf.lookup(self.cfg.odom_frame, self.cfg.robot_base_frame, stamp_ns)
        except TransformError:
            return None
        return t.pose2()

    def observation(self, scan: LaserScan) -> Scan:
        """``scan`` as the costmaps and the collision monitor take it, de-skewed
        to mid-revolution once (both read the same scan, one from the inbox
        and one from the newest-scan holder)."""
        if self._observed is None or self._observed[0] != scan.stamp_ns:
            beams = self.intake.beams(self.tf, scan)
            self._observed = (scan.stamp_ns, wire.scan(scan, beams))
        return self._observed[1]

    def laser_pose(self, robot: Pose2) -> Pose2:
        """The laser in the global frame, from the shared robot description."""
        m = self.robot.laser
        return robot.compose(Pose2(m.x, m.y, m.yaw))


def _planar(p) -> Pose2:
    return Pose2(p.x, p.y, p.yaw)
