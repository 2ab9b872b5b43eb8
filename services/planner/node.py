"""The planner node: map, scans and goals in; cmd_vel, plan, costmaps and status out."""

from __future__ import annotations

import logging
import math
import time
import uuid
from logging import DEBUG, WARNING

import numpy as np

from mecanav.deskew import mid_revolution_ns
from mecanav.runtime import (
    Call,
    Node,
    Sample,
    Tick,
)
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
from schemas.status import Level
from services.planner import wire
from services.planner.background import BackgroundPlanner
from services.planner.core import (
    CollisionMonitor,
    Controller,
    Costmap,
    GlobalPlanner,
    Navigator,
    NavProgress,
    NavState,
    NavStep,
    SafetyAction,
    inflation_for,
)
from services.planner.core.navigator import TERMINAL
from services.planner.core.trust import LocalizationGate, Trust
from services.planner.costmaps import Costmaps
from services.planner.lookup import Lookup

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
    """The node's wiring: goals, the navigator, the collision monitor and
    status, over the robot's lookups (:class:`Lookup`) and the costmaps
    (:class:`Costmaps`)."""

    def __init__(self, config, node: Node) -> None:
        self.cfg = config.planner
        self.robot = config.robot
        self.node = node
        self.keys = node.keys
        self.lookup = Lookup(config, node)
        self.costmaps = Costmaps(config, node)
        c = self.cfg.costmap
        footprint = self.costmaps.footprint
        inflation = inflation_for(
            footprint, c.inflation_radius_m, c.cost_scaling_factor
        )
        controller = Controller(
            self.cfg.controller,
            self.robot.limits,
            self.costmaps.controller_footprint(),
            inflation,
            body=footprint,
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
        self.monitor = CollisionMonitor(self.cfg.safety, footprint)
        self.safety_action = SafetyAction.CLEAR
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
        self.goal_id = ""
        self.was_active = False
        self.last_status: NavProgress | None = None
        self.next_status_ns = 0

    # -- inputs -------------------------------------------------------------

    def on_map(self, grid: OccupancyGrid) -> None:
        self.costmaps.on_map(grid)

    def on_scan(self, scan: LaserScan) -> None:
        self.costmaps.on_scan(scan, self.lookup)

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
        global_costmap = self.costmaps.global_costmap
        if global_costmap is None:
            return NavigateToPoseResponse(
                ok=False, error_code="NoMap", error="no map received yet on map"
            )
        problem = self.untrusted()
        if problem is not None:
            return NavigateToPoseResponse(
                ok=False, error_code="NotLocalized", error=problem
            )
        goal = request.goal.pose.to_2d()
        costmap = global_costmap.costmap()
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
        robot = self.lookup.pose(now_ns)
        global_costmap = self.costmaps.global_costmap
        active = self.navigator.state not in TERMINAL
        self.note_pose(robot is not None, active, now_ns)
        if robot is None or global_costmap is None:
            if active:
                self.command(Twist2(), now_ns)
            return
        self.costmaps.local.update_pose(robot)
        local = self.costmaps.local.costmap()
        if active and not self.trusted(now_ns):
            active = False
        if active:
            step = self.navigator.tick(
                now_s=now_ns / 1e9,
                pose=robot,
                velocity=self.lookup.velocity,
                global_costmap=global_costmap.costmap(),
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
            self.costmaps.clear_obstacles()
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
        self.monitor.update(
            self.lookup.observation(scan),
            self.lookup.laser_on_robot,
            self.lookup.odom_pose(mid_revolution_ns(scan)),
        )

    def command(self, velocity: Twist2, now_ns: int) -> None:
        """Publish ``velocity`` as cmd_vel after the collision monitor."""
        if self.cfg.safety.enabled:
            self.update_monitor()
            verdict = self.monitor.check(velocity, self.lookup.odom_pose())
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
        robot = self.lookup.pose(now_ns)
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
        level: Level
        if self.costmaps.global_costmap is None:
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
        self.costmaps.publish_due(now_ns, local)
