"""The local controller: DWA with lateral velocity for the holonomic base.

Each cycle samples (vx, vy, wz) inside the dynamic window (current velocity ±
acceleration · period, within the velocity limits), rolls every sample out for
``sim_time_s``, drops rollouts whose footprint touches a lethal or unknown cell
of the local costmap and scores the rest as base_local_planner does
(Gerkey & Konolige 2008): distance to the path, distance to a carrot ahead on
the path, obstacle cost, and heading error (to the path's direction far from the
goal, to the goal yaw near it). Close to the goal it drives straight at it with a
speed it can stop from; once inside the xy tolerance it latches and only
rotates, so it cannot dither around the goal. Those two motions are checked
along the path the control law itself will take (braking to the goal, the
turn decaying at the goal yaw), not holding this cycle's command for the
whole horizon, which would run past the goal into whatever lies behind it.

Two footprints: the ``clearance`` one the controller keeps free (the body
plus the collision monitor's stop zone and the grid's resolution), and the
``body`` itself. A robot that finds itself inside the clearance margin (a
new scan marked a cell, localization moved it) may take any motion that
leaves the margin within the horizon, never re-enters it, and on the way
never presses the body's outline further onto a mark: it backs away from
a chair leg instead of freezing beside it.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from mecanav.se2 import Pose2, Twist2, wrap_angle

from .costmap import INSCRIBED, LETHAL, MAX_NON_OBSTACLE, NO_INFORMATION, Costmap
from .errors import InvalidInput
from .footprint import Footprint
from .inflation import Inflation, inflation_cost
from .rollout import clear_rollouts, collides, footprint_costs, rollout
from .search import GridGraph


class ControlStatus(enum.Enum):
    FOLLOWING = "following"
    ROTATING = "rotating"
    ARRIVED = "arrived"
    NO_VALID_TRAJECTORY = "no_valid_trajectory"


@dataclass(frozen=True, slots=True)
class ControlResult:
    """One cycle's command (body frame) and how far the goal still is."""

    command: Twist2
    status: ControlStatus
    distance_to_goal_m: float
    yaw_error_rad: float


def stopping_speed(distance: float, accel: float, dt_s: float) -> float:
    """The largest speed from which braking at ``accel`` stops within ``distance``.

    One more period at v, then braking: v·dt + v²/(2a) = d, solved for v; it is
    also never more than d/dt, so one period cannot overshoot.
    """
    d = max(distance, 0.0)
    v = accel * (-dt_s + math.sqrt(dt_s * dt_s + 2.0 * d / accel))
    return min(v, d / dt_s)


class _Outline:
    """One footprint's collision test on a costmap (outline cached per resolution)."""

    def __init__(self, footprint: Footprint, inflation: Inflation) -> None:
        self._footprint = footprint
        self._inflation = inflation
        self._points: dict[float, np.ndarray] = {}
        self._clear_below: dict[float, int] = {}

    def _at(self, res: float) -> tuple[np.ndarray, int]:
        """The outline points and the clear-below centre cost at ``res``."""
        if res not in self._points:
            # Outline points half a cell apart: no lethal cell fits between two.
            self._points[res] = self._footprint.perimeter(spacing_m=0.5 * res)
            # The centre cost below which the whole footprint is clear: the
            # centre point and the touched point each sit up to half a cell
            # diagonal from the centres of their cells, whose distance the
            # inflation measured.
            reach = self._footprint.circumscribed_radius_m + res * math.sqrt(2.0)
            self._clear_below[res] = int(
                inflation_cost(np.array(reach), self._inflation)
            )
        return self._points[res], self._clear_below[res]

    def hits(
        self, costmap: Costmap, poses: np.ndarray, centre: np.ndarray | None = None
    ) -> np.ndarray:
        """Per pose (..., 3): does the footprint there meet a lethal/unknown cell?"""
        points, clear_below = self._at(costmap.geometry.resolution_m)
        return collides(costmap, poses, points, clear_below, centre)

    def clear(
        self, costmap: Costmap, poses: np.ndarray, centre: np.ndarray | None = None
    ) -> np.ndarray:
        """Per rollout (S, T, 3): does the footprint stay off lethal/unknown cells?"""
        points, clear_below = self._at(costmap.geometry.resolution_m)
        return clear_rollouts(costmap, poses, points, clear_below, centre)

    def overlap(self, costmap: Costmap, poses: np.ndarray) -> np.ndarray:
        """Per pose (..., 3): how many outline points lie on lethal/unknown cells."""
        points, _ = self._at(costmap.geometry.resolution_m)
        edge = footprint_costs(costmap, poses, points)[..., :-1]
        return ((edge == LETHAL) | (edge == NO_INFORMATION)).sum(axis=-1)


class Controller:
    """Turns a global plan, the robot's state and the local costmap into commands.

    Parameters
    ----------
    cfg : a ``ControllerConfig``.
    limits : the base's ``Limits`` (max_vel_x/y/theta, acc_lim_x/y/theta).
    footprint : the footprint kept clear (padding and safety margin included).
    inflation : the local costmap's inflation, to skip outline checks far
        from obstacles.
    body : the footprint that must never touch an obstacle, inside
        ``footprint``; a robot already inside the margin between the two may
        move out of it. Default: ``footprint`` (no margin to move out of).
    """

    def __init__(
        self,
        cfg,
        limits,
        footprint: Footprint,
        inflation: Inflation,
        body: Footprint | None = None,
    ) -> None:
        self.cfg = cfg
        self._clearance = _Outline(footprint, inflation)
        self._body = None if body is None else _Outline(body, inflation)
        self.dt_s = 1.0 / cfg.frequency_hz
        self._vmax = np.array(
            [limits.max_vel_x, limits.max_vel_y, limits.max_vel_theta]
        )
        self._amax = np.array(
            [limits.acc_lim_x, limits.acc_lim_y, limits.acc_lim_theta]
        )
        self._times = np.linspace(
            cfg.sim_time_s / cfg.sim_steps, cfg.sim_time_s, cfg.sim_steps
        )
        self._plan: np.ndarray | None = None
        self._latched = False
        self._xy_tolerance_m = cfg.xy_goal_tolerance_m
        self._yaw_tolerance_rad = cfg.yaw_goal_tolerance_rad

    def set_tolerances(
        self, xy_m: float | None = None, yaw_rad: float | None = None
    ) -> None:
        """Goal tolerances for the current goal; None keeps the configured ones."""
        for value, what in ((xy_m, "xy"), (yaw_rad, "yaw")):
            if value is not None and not value > 0.0:
                raise InvalidInput(f"{what} goal tolerance must be > 0, got {value}")
        self._xy_tolerance_m = self.cfg.xy_goal_tolerance_m if xy_m is None else xy_m
        self._yaw_tolerance_rad = (
            self.cfg.yaw_goal_tolerance_rad if yaw_rad is None else yaw_rad
        )

    def set_plan(self, poses: np.ndarray) -> None:
        """Follow a new plan (n, 3) x, y, yaw; the goal is its last pose."""
        poses = np.asarray(poses, dtype=np.float64)
        if poses.ndim != 2 or poses.shape[1] != 3 or len(poses) == 0:
            raise InvalidInput(f"a plan is an (n, 3) array of poses, got {poses.shape}")
        goal_changed = self._plan is None or not np.allclose(poses[-1], self._plan[-1])
        self._plan = poses.copy()
        if goal_changed:
            self._latched = False

    def compute(self, pose: Pose2, velocity: Twist2, costmap: Costmap) -> ControlResult:
        """This cycle's command.

        Parameters
        ----------
        pose : the robot in the costmap's (and plan's) frame.
        velocity : the robot's current body-frame velocity.
        costmap : the local costmap, inflated with ``inflation``.
        """
        if self._plan is None:
            raise InvalidInput("compute() needs a plan: call set_plan() first")
        cfg = self.cfg
        goal = self._plan[-1]
        dist = math.hypot(goal[0] - pose.x, goal[1] - pose.y)
        yaw_err = float(wrap_angle(goal[2] - pose.yaw))
        v0 = np.array([velocity.vx, velocity.vy, velocity.wz])
        lo = np.maximum(v0 - self._amax * self.dt_s, -self._vmax)
        hi = np.minimum(v0 + self._amax * self.dt_s, self._vmax)

        inside = dist <= self._xy_tolerance_m
        settled = math.hypot(v0[0], v0[1]) <= cfg.stopped_speed
        if inside and settled and cfg.latch_xy_goal_tolerance:
            self._latched = True
        if self._latched or (inside and settled):
            return self._rotate(pose, v0, lo, hi, costmap, dist, yaw_err)

        if dist <= cfg.final_approach_m:
            command = self._toward(pose, goal[:2], goal[2], v0, lo, hi, dist)
            path = self._closed_loop(pose, v0, self._approach_law(goal))
            if self._valid(pose, path, costmap).all():
                return self._result(command, ControlStatus.FOLLOWING, dist, yaw_err)
        return self._dwa(pose, v0, lo, hi, costmap, dist, yaw_err)

    def _approach_law(self, goal: np.ndarray):
        def law(pose: Pose2, v: np.ndarray, lo, hi) -> np.ndarray:
            dist = math.hypot(goal[0] - pose.x, goal[1] - pose.y)
            return self._toward(pose, goal[:2], goal[2], v, lo, hi, dist)

        return law

    def _rotate_law(self, goal_yaw: float):
        def law(pose: Pose2, v: np.ndarray, lo, hi) -> np.ndarray:
            rate = self._yaw_rate(float(wrap_angle(goal_yaw - pose.yaw)))
            return np.clip(np.array([0.0, 0.0, rate]), lo, hi)

        return law

    def _closed_loop(self, pose: Pose2, v0: np.ndarray, law) -> np.ndarray:
        """Poses (1, T, 3) the robot takes over the horizon when ``law(pose,
        velocity, lo, hi)`` picks each period's command within the window."""
        times = self._times
        out = np.empty((1, len(times), 3))
        here, v, t = pose, v0, 0.0
        for k, t_next in enumerate(times):
            lo = np.maximum(v - self._amax * self.dt_s, -self._vmax)
            hi = np.minimum(v + self._amax * self.dt_s, self._vmax)
            v = law(here, v, lo, hi)
            out[0, k] = rollout(here, v[None, :], np.array([t_next - t]))[0, 0]
            here, t = Pose2(*out[0, k]), t_next
        return out

    def _result(self, command, status, dist, yaw_err) -> ControlResult:
        return ControlResult(
            command=Twist2(float(command[0]), float(command[1]), float(command[2])),
            status=status,
            distance_to_goal_m=dist,
            yaw_error_rad=yaw_err,
        )

    def _speed(self, error: float, accel: float) -> float:
        stop = stopping_speed(error, accel, self.dt_s)
        return min(stop, self.cfg.approach_gain_per_s * error)

    def _yaw_rate(self, yaw_err: float) -> float:
        speed = self._speed(abs(yaw_err), self._amax[2])
        return math.copysign(min(speed, self._vmax[2]), yaw_err)

    def _rotate(self, pose, v0, lo, hi, costmap, dist, yaw_err) -> ControlResult:
        cfg = self.cfg
        want = np.array([0.0, 0.0, self._yaw_rate(yaw_err)])
        command = np.clip(want, lo, hi)
        aligned = abs(yaw_err) <= self._yaw_tolerance_rad
        # Arrived: inside both tolerances and either already still, or the
        # decaying turn has come to (almost) nothing.
        still = np.all(np.abs(v0) <= cfg.stopped_speed)
        if aligned and (still or np.all(np.abs(command) <= cfg.stopped_speed)):
            return self._result(np.zeros(3), ControlStatus.ARRIVED, dist, yaw_err)
        assert self._plan is not None  # compute() checked
        path = self._closed_loop(pose, v0, self._rotate_law(float(self._plan[-1, 2])))
        if not self._valid(pose, path, costmap).all():
            return self._result(
                self._brake(lo, hi), ControlStatus.NO_VALID_TRAJECTORY, dist, yaw_err
            )
        return self._result(command, ControlStatus.ROTATING, dist, yaw_err)

    def _brake(self, lo, hi) -> np.ndarray:
        return np.clip(np.zeros(3), lo, hi)

    def _toward(self, pose, target_xy, target_yaw, v0, lo, hi, dist) -> np.ndarray:
        """Straight at a point at a speed it can stop from, turning to the yaw."""
        dx, dy = target_xy[0] - pose.x, target_xy[1] - pose.y
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        bx, by = c * dx + s * dy, -s * dx + c * dy
        # Brake on the slower of the two axes' accelerations, cap by both axes.
        accel = min(self._amax[0], self._amax[1])
        speed = self._speed(dist, accel)
        unit = np.array([bx, by]) / max(dist, 1e-12)
        cap = np.min(self._vmax[:2] / np.maximum(np.abs(unit), 1e-12))
        lin = unit * min(speed, cap)
        wz = self._yaw_rate(float(wrap_angle(target_yaw - pose.yaw)))
        return np.clip(np.array([lin[0], lin[1], wz]), lo, hi)

    def _valid(
        self,
        pose: Pose2,
        poses: np.ndarray,
        costmap: Costmap,
        centre: np.ndarray | None = None,
    ) -> np.ndarray:
        """Per rollout (S, T, 3) from ``pose``: may the robot take it?"""
        here = np.array([[[pose.x, pose.y, pose.yaw]]])
        if self._body is None or not self._clearance.hits(costmap, here)[0, 0]:
            return self._clearance.clear(costmap, poses, centre)
        margin = self._clearance.hits(costmap, poses, centre)
        # Inside the margin already: leave it within the horizon, never come
        # back, and on the way out never press the body further in.
        out = np.logical_or.accumulate(~margin, axis=1)
        leaves = ~(margin & out).any(axis=1) & ~margin[:, -1]
        chosen = np.flatnonzero(leaves)
        if chosen.size:
            depth = self._body.overlap(costmap, poses[chosen])
            before = np.concatenate(
                (
                    np.broadcast_to(
                        self._body.overlap(costmap, here)[0], (chosen.size, 1)
                    ),
                    depth[:, :-1],
                ),
                axis=1,
            )
            leaves[chosen] = (depth <= before).all(axis=1)
        return leaves

    def collides(
        self, pose: Pose2, commands: np.ndarray, costmap: Costmap
    ) -> np.ndarray:
        """Per command (S, 3): would holding it for ``sim_time_s`` be refused?"""
        return ~self._valid(pose, rollout(pose, commands, self._times), costmap)

    def _dwa(self, pose, v0, lo, hi, costmap, dist, yaw_err) -> ControlResult:
        cfg = self.cfg
        plan = self._plan
        assert plan is not None  # compute() checked
        local, carrot_xy, carrot_yaw = self._local_path(pose, costmap)
        target_yaw = plan[-1, 2] if dist <= cfg.heading_blend_m else carrot_yaw
        carrot_dist = math.hypot(carrot_xy[0] - pose.x, carrot_xy[1] - pose.y)
        grids = np.meshgrid(
            np.linspace(lo[0], hi[0], cfg.vx_samples),
            np.linspace(lo[1], hi[1], cfg.vy_samples),
            np.linspace(lo[2], hi[2], cfg.wz_samples),
            indexing="ij",
        )
        samples = np.column_stack([g.ravel() for g in grids])
        direct = self._toward(pose, carrot_xy, target_yaw, v0, lo, hi, carrot_dist)
        samples = np.vstack((samples, direct, np.clip(np.zeros(3), lo, hi)))

        poses = rollout(pose, samples, self._times)
        centre = costmap.cost_at(poses[..., 0], poses[..., 1])
        valid = self._valid(pose, poses, costmap, centre)
        if not valid.any():
            return self._result(
                self._brake(lo, hi), ControlStatus.NO_VALID_TRAJECTORY, dist, yaw_err
            )
        end = poses[:, -1, :]
        path_d = np.sqrt(
            ((end[:, None, :2] - local[None, :, :2]) ** 2).sum(axis=2).min(axis=1)
        )
        goal_d = self._carrot_distance(costmap, pose, carrot_xy, end)
        known = np.where(centre >= INSCRIBED, MAX_NON_OBSTACLE, centre)
        occ = known.max(axis=1) / MAX_NON_OBSTACLE
        heading = np.abs(wrap_angle(end[:, 2] - target_yaw))
        score = (
            cfg.path_distance_bias * path_d
            + cfg.goal_distance_bias * goal_d
            + cfg.occdist_scale * occ
            + cfg.heading_bias * heading
        )
        score[~valid] = np.inf
        best = samples[int(np.argmin(score))]
        # Standing still is a safe choice, but not progress: when it is the best
        # left and the robot is already still, it is stuck.
        still = cfg.stopped_speed
        if np.all(np.abs(best) <= still) and np.all(np.abs(v0) <= still):
            return self._result(best, ControlStatus.NO_VALID_TRAJECTORY, dist, yaw_err)
        return self._result(best, ControlStatus.FOLLOWING, dist, yaw_err)

    def _carrot_distance(self, costmap, pose, carrot_xy, points) -> np.ndarray:
        """Distance to the carrot around obstacles (base_local_planner's goal map).

        A wavefront over the traversable cells of the part of the local costmap
        that holds the robot's reach and the carrot; points it does not reach get
        their straight-line distance plus that part's diagonal.
        """
        straight = np.hypot(points[:, 0] - carrot_xy[0], points[:, 1] - carrot_xy[1])
        geo = costmap.geometry
        res = geo.resolution_m
        reach = float(np.abs(points[:, :2] - [pose.x, pose.y]).max()) + 2.0 * res
        x0 = min(pose.x - reach, carrot_xy[0] - 2.0 * res)
        x1 = max(pose.x + reach, carrot_xy[0] + 2.0 * res)
        y0 = min(pose.y - reach, carrot_xy[1] - 2.0 * res)
        y1 = max(pose.y + reach, carrot_xy[1] + 2.0 * res)
        r0, c0 = (int(v) for v in geo.world_to_cell(x0, y0))
        r1, c1 = (int(v) + 1 for v in geo.world_to_cell(x1, y1))
        r0, c0 = max(r0, 0), max(c0, 0)
        r1, c1 = min(r1, geo.rows), min(c1, geo.cols)
        c_row, c_col = (int(v) for v in geo.world_to_cell(*carrot_xy))
        if not (r0 <= c_row < r1 and c0 <= c_col < c1):
            return straight
        passable = costmap.cost[r0:r1, c0:c1] < INSCRIBED
        if not passable[c_row - r0, c_col - c0]:
            return straight
        graph = GridGraph(passable, np.ones(passable.shape), res)
        field = graph.distance_field(graph.node(c_row - r0, c_col - c0))
        row, col = geo.world_to_cell(points[:, 0], points[:, 1])
        row, col = row - r0, col - c0
        inside = (row >= 0) & (row < r1 - r0) & (col >= 0) & (col < c1 - c0)
        out = straight + res * math.hypot(r1 - r0, c1 - c0)
        values = np.full(len(points), np.inf)
        values[inside] = field[row[inside], col[inside]]
        reached = np.isfinite(values)
        out[reached] = values[reached]
        return out

    def _local_path(self, pose, costmap) -> tuple[np.ndarray, np.ndarray, float]:
        """The unblocked path ahead of the robot and the carrot on it.

        The carrot is the first path pose at least ``lookahead_m`` along the path
        past the nearest pose that the local costmap does not block, so an
        obstacle the map does not show pulls the carrot beyond it.
        """
        plan = self._plan
        assert plan is not None  # compute() checked
        d2 = (plan[:, 0] - pose.x) ** 2 + (plan[:, 1] - pose.y) ** 2
        nearest = int(np.argmin(d2))
        ahead = plan[nearest:]
        step = np.hypot(*np.diff(ahead[:, :2], axis=0).T)
        along = np.concatenate(([0.0], np.cumsum(step)))
        cost = costmap.cost_at(ahead[:, 0], ahead[:, 1])
        free = (cost < INSCRIBED) | (cost == NO_INFORMATION)
        reach = self.cfg.lookahead_m + float(self._vmax[:2].max()) * self.cfg.sim_time_s
        window = along <= reach
        candidates = np.flatnonzero(free & (along >= self.cfg.lookahead_m))
        if candidates.size:
            carrot = int(candidates[0])
        else:
            carrot = len(ahead) - 1
        window |= np.arange(len(ahead)) <= carrot
        local = ahead[window & free]
        if len(local) == 0:
            local = ahead[carrot : carrot + 1]
        return local, ahead[carrot, :2], float(ahead[carrot, 2])
