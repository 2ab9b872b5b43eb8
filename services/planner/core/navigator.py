"""Navigate-to-pose: plan, follow, replan, recover, and say how it ended.

States::

    idle ─start→ following ⇄ rotating (at the goal) ─arrived→ succeeded
                  │  ↑ replan at replan_frequency_hz or when the path is blocked
                  └→ recovering (clear local costmap → rotate in place → back off
                     at escape_vel) ─→ following, or failed after max_retries
    any active state ─cancel→ cancelled, ─abort→ failed

The navigator reads no clock: every call carries ``now_s`` from the caller's
clock (wall or simulated), so it runs faster than real time in simulation.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from mecanav.se2 import Pose2, Twist2

from .controller import Controller, ControlStatus
from .costmap import Costmap
from .errors import PlanningError
from .path import Plan, nearest_index, path_blocked, polyline_length


class NavState(enum.Enum):
    IDLE = "idle"
    FOLLOWING = "following"
    ROTATING = "rotating"
    RECOVERING = "recovering"
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    CANCELLED = "cancelled"


TERMINAL = (NavState.IDLE, NavState.SUCCEEDED, NavState.FAILED, NavState.CANCELLED)


class Recovery(enum.Enum):
    CLEAR_COSTMAP = "clear_costmap"
    ROTATE = "rotate"
    BACK_OFF = "back_off"


@dataclass(frozen=True, slots=True)
class NavProgress:
    """Feedback for ``nav/status``: state, why it failed, and what is left.

    ``error_code`` names the last failure: a planner exception's class name
    (``GoalOccupied``, ``NoValidPathCouldBeFound`` …), ``NoValidTrajectory``
    or ``NoProgress``; ``reason`` says it in words.
    """

    state: NavState
    reason: str = ""
    error_code: str = ""
    distance_remaining_m: float = 0.0
    eta_s: float = 0.0
    recoveries: int = 0


@dataclass(frozen=True, slots=True)
class NavStep:
    """One tick's output.

    command : body-frame velocity to send.
    status : the navigation's state after this tick.
    plan : the new global plan when one was made this tick, else None.
    clear_local_costmap : the caller should forget the local obstacle layer.
    """

    command: Twist2
    status: NavProgress
    plan: Plan | None = None
    clear_local_costmap: bool = False


class PathPlanner(Protocol):
    """What the navigator asks of its planner (a ``GlobalPlanner``, or one
    that plans in the background and answers None until it is done)."""

    def plan(self, costmap: Costmap, start: Pose2, goal: Pose2) -> Plan | None: ...
    def path_cost(self, costmap: Costmap, poses: np.ndarray) -> float: ...


class Navigator:
    """Drives one goal at a time with a ``GlobalPlanner`` and a ``Controller``.

    Parameters
    ----------
    cfg : the ``PlannerConfig`` (global_planner, recovery sections are read).
    planner, controller : the cores it drives. ``planner.plan`` may return None
        for "no new plan yet" (a planner working in the background); the
        navigator then keeps following the plan it has.
    limits : the base's ``Limits``.
    """

    def __init__(
        self, cfg, planner: PathPlanner, controller: Controller, limits
    ) -> None:
        self.cfg = cfg
        self.planner = planner
        self.controller = controller
        self._limits = limits
        self._state = NavState.IDLE
        self._reason = ""
        self._error_code = ""
        self._goal: Pose2 | None = None
        self._plan: Plan | None = None
        self._planned_at = -math.inf
        self._recoveries = 0
        self._recovery: Recovery | None = None
        self._recovery_until = 0.0
        self._progress_pose: Pose2 | None = None
        self._progress_at = 0.0
        self._last_tick_s = -math.inf
        self._remaining_m = 0.0
        self._eta_s = 0.0

    @property
    def state(self) -> NavState:
        return self._state

    @property
    def goal(self) -> Pose2 | None:
        return self._goal

    def status(self) -> NavProgress:
        return NavProgress(
            state=self._state,
            reason=self._reason,
            error_code=self._error_code,
            distance_remaining_m=self._remaining_m,
            eta_s=self._eta_s,
            recoveries=self._recoveries,
        )

    def start(
        self,
        goal: Pose2,
        now_s: float,
        xy_tolerance_m: float | None = None,
        yaw_tolerance_rad: float | None = None,
    ) -> NavProgress:
        """Begin (or preempt with) a new goal; the next tick plans.

        Tolerances of None are the controller's configured ones.
        """
        self.controller.set_tolerances(xy_tolerance_m, yaw_tolerance_rad)
        self._goal = goal
        self._plan = None
        self._planned_at = -math.inf
        self._recoveries = 0
        self._recovery = None
        self._progress_pose = None
        self._progress_at = now_s
        self._state = NavState.FOLLOWING
        self._reason = ""
        self._error_code = ""
        return self.status()

    def cancel(self) -> NavProgress:
        """Stop pursuing the goal; the robot is commanded to stop."""
        if self._state not in TERMINAL:
            self._state = NavState.CANCELLED
            self._reason = "cancelled by request"
        return self.status()

    def abort(self, error_code: str, reason: str) -> NavProgress:
        """End the goal as failed for a reason found outside (the robot's
        pose cannot be trusted); the robot is commanded to stop."""
        if self._state not in TERMINAL:
            self._state = NavState.FAILED
            self._error_code = error_code
            self._reason = reason
        return self.status()

    def tick(
        self,
        now_s: float,
        pose: Pose2,
        velocity: Twist2,
        global_costmap: Costmap,
        local_costmap: Costmap,
    ) -> NavStep:
        """Advance one controller period; poses and costmaps in one frame."""
        if self._state in TERMINAL:
            return NavStep(command=self._stop(velocity), status=self.status())
        if now_s - self._last_tick_s > self.cfg.recovery.tick_gap_s:
            # Not driven in the meantime: standing still then was not stalling.
            self._progress_pose = None
        self._last_tick_s = now_s
        if self._state is NavState.RECOVERING:
            return self._recover(now_s, pose, velocity, global_costmap, local_costmap)

        assert self._goal is not None  # start() set it: idle is terminal
        new_plan = None
        if self._needs_plan(now_s, pose, global_costmap):
            try:
                new_plan = self.planner.plan(global_costmap, pose, self._goal)
            except PlanningError as exc:
                return self._begin_recovery(
                    now_s, velocity, type(exc).__name__, str(exc)
                )
            if new_plan is not None and self._keeps_plan(
                pose, new_plan, global_costmap
            ):
                new_plan = None
                self._planned_at = now_s
            if new_plan is not None:
                self._plan = new_plan
                self._planned_at = now_s
                self.controller.set_plan(new_plan.poses)
        if self._plan is None:
            # The planner is still working on the first plan: wait, stopped.
            return NavStep(command=self._stop(velocity), status=self.status())

        result = self.controller.compute(pose, velocity, local_costmap)
        self._feedback(pose, result.yaw_error_rad)
        if result.status is ControlStatus.ARRIVED:
            self._state = NavState.SUCCEEDED
            self._remaining_m = self._eta_s = 0.0
            return NavStep(command=result.command, status=self.status(), plan=new_plan)
        if result.status is ControlStatus.NO_VALID_TRAJECTORY:
            return self._begin_recovery(
                now_s, velocity, "NoValidTrajectory", "no valid trajectory"
            )
        if self._stalled(now_s, pose, result.status):
            return self._begin_recovery(now_s, velocity, "NoProgress", "no progress")
        rotating = result.status is ControlStatus.ROTATING
        self._state = NavState.ROTATING if rotating else NavState.FOLLOWING
        return NavStep(command=result.command, status=self.status(), plan=new_plan)

    def _needs_plan(self, now_s: float, pose: Pose2, costmap: Costmap) -> bool:
        if self._plan is None:
            return True
        goal = self._goal
        assert goal is not None  # only tick() asks, past its check
        # Close to the goal the controller's final approach owns the motion.
        if math.hypot(goal.x - pose.x, goal.y - pose.y) <= (
            self.controller.cfg.final_approach_m
        ):
            return False
        period = 1.0 / self.cfg.global_planner.replan_frequency_hz
        if now_s - self._planned_at >= period:
            return True
        here = nearest_index(self._plan.poses, pose.x, pose.y)
        return path_blocked(costmap, self._plan.poses, from_index=here)

    def _keeps_plan(self, pose: Pose2, new: Plan, costmap: Costmap) -> bool:
        """Whether the plan being followed stays: the replan must be cheaper by
        ``keep_plan_margin``, or two near-equal ways round an obstacle (left
        of it, right of it) take turns at each replan and the robot dithers
        between them."""
        if self._plan is None:
            return False
        poses = self._plan.poses
        here = nearest_index(poses, pose.x, pose.y)
        rest = np.vstack(([pose.x, pose.y, pose.yaw], poses[here:]))
        current = self.planner.path_cost(costmap, rest)
        replan = self.planner.path_cost(costmap, new.poses)
        margin = self.cfg.global_planner.keep_plan_margin
        return math.isfinite(current) and replan > (1.0 - margin) * current

    def _stalled(self, now_s: float, pose: Pose2, status: ControlStatus) -> bool:
        rec = self.cfg.recovery
        if status is ControlStatus.ROTATING:
            self._progress_pose, self._progress_at = pose, now_s
            return False
        if self._progress_pose is None:
            self._progress_pose, self._progress_at = pose, now_s
            return False
        moved = math.hypot(
            pose.x - self._progress_pose.x, pose.y - self._progress_pose.y
        )
        if moved >= rec.progress_m:
            self._progress_pose, self._progress_at = pose, now_s
            return False
        return now_s - self._progress_at > rec.controller_patience_s

    def _feedback(self, pose: Pose2, yaw_error_rad: float) -> None:
        assert self._plan is not None  # tick() waits without one
        poses = self._plan.poses
        here = nearest_index(poses, pose.x, pose.y)
        remaining = polyline_length(poses[here:]) + math.hypot(
            poses[here, 0] - pose.x, poses[here, 1] - pose.y
        )
        self._remaining_m = remaining
        # A rough ETA: cruise at the x limit, then turn at the yaw-rate limit.
        self._eta_s = remaining / self._limits.max_vel_x + abs(yaw_error_rad) / (
            self._limits.max_vel_theta
        )

    def _begin_recovery(self, now_s, velocity, code: str, why: str) -> NavStep:
        rec = self.cfg.recovery
        self._error_code = code
        reason = f"{code}: {why}"
        if self._recoveries >= rec.max_retries:
            self._state = NavState.FAILED
            self._reason = f"{reason} (after {self._recoveries} recoveries)"
            return NavStep(command=self._stop(velocity), status=self.status())
        order = list(Recovery)
        self._recovery = order[self._recoveries % len(order)]
        self._recoveries += 1
        self._state = NavState.RECOVERING
        self._reason = reason
        self._recovery_until = now_s + self._recovery_duration(self._recovery)
        clear = self._recovery is Recovery.CLEAR_COSTMAP
        return NavStep(
            command=self._stop(velocity),
            status=self.status(),
            clear_local_costmap=clear,
        )

    def _recovery_duration(self, recovery: Recovery) -> float:
        rec = self.cfg.recovery
        if recovery is Recovery.ROTATE:
            # Half a turn at half the yaw-rate limit: the laser sees around.
            return math.pi / (0.5 * self._limits.max_vel_theta)
        if recovery is Recovery.BACK_OFF:
            return rec.escape_distance_m / abs(rec.escape_vel)
        return 0.0

    def _recover(self, now_s, pose, velocity, global_costmap, local_costmap):
        if now_s >= self._recovery_until:
            self._recovery = None
            self._state = NavState.FOLLOWING
            self._plan = None  # replan from where the recovery left the robot
            self._progress_pose, self._progress_at = pose, now_s
            return NavStep(command=self._stop(velocity), status=self.status())
        if self._recovery is Recovery.ROTATE:
            want = Twist2(0.0, 0.0, 0.5 * self._limits.max_vel_theta)
        else:
            want = Twist2(self.cfg.recovery.escape_vel, 0.0, 0.0)
        command = self._ramp(velocity, want)
        if not self._safe(pose, command, local_costmap):
            # This motion would collide: stand still for the rest of the
            # recovery's time instead, as a person beside the robot or a box
            # dropped in its way may well be gone by then.
            command = self._stop(velocity)
        return NavStep(command=command, status=self.status())

    def _safe(self, pose: Pose2, command: Twist2, costmap: Costmap) -> bool:
        u = np.array([[command.vx, command.vy, command.wz]])
        return not self.controller.collides(pose, u, costmap)[0]

    def _ramp(self, velocity: Twist2, want: Twist2) -> Twist2:
        """``want`` approached within one period's acceleration limits."""
        dt = 1.0 / self.controller.cfg.frequency_hz
        lim = self._limits
        return Twist2(
            _toward(velocity.vx, want.vx, lim.acc_lim_x * dt),
            _toward(velocity.vy, want.vy, lim.acc_lim_y * dt),
            _toward(velocity.wz, want.wz, lim.acc_lim_theta * dt),
        )

    def _stop(self, velocity: Twist2) -> Twist2:
        return self._ramp(velocity, Twist2())


def _toward(value: float, target: float, max_step: float) -> float:
    return value + float(np.clip(target - value, -max_step, max_step))
