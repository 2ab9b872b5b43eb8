"""Missions on the whole stack in the simulator: ``mecanav bench missions``.

sim (firmware in the loop) + base_driver + lidar + imu_bridge + fusion + amcl +
planner, each its own process on a private router (``harness.stack``), in sim
time. The bench's node publishes the world's map on the latched ``map`` key
(amcl and the planner read it from there) and amcl starts around the world's
start pose. Each goal goes to ``nav/navigate``; its ``nav/result`` ends the
mission, which is then judged against ``sim/truth``, not against what the
robot believes: final errors include the localization's.

The worlds are the built-in ones with their unmapped static obstacles (boxes,
circles); their moving boxes are left out, because a mover that walks into a
robot standing still is a collision no planner can prevent and would say
nothing about this one. Several goals lie behind an unmapped obstacle, so the
plan on the map runs through it and only the scans can show the way round.
"""

from __future__ import annotations

import math
import statistics
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from harness.sim_config import DRIVERS, amcl_at, run_config, still_world
from harness.stack import Part, Stack
from mecanav.benchmark import Metric, Progress
from mecanav.mapfile import to_message
from mecanav.runtime import ServiceError, ServiceUnavailable
from mecanav.se2 import Pose2
from schemas import NavigateToPoseRequest, Pose, PoseStamped
from services.planner.config import GlobalPlannerConfig
from services.planner.core import (
    Footprint,
    GlobalCostmap,
    GlobalPlanner,
    GridGeometry,
    PlanningError,
)
from services.planner.core.path import polyline_length
from services.sim.worlds import LoadedWorld, load_world

SERVICES = ("sim", *DRIVERS, "fusion", "amcl", "planner")


@dataclass(frozen=True, slots=True)
class Goal:
    """A goal pose in the map frame (yaw in degrees) and why it is there."""

    x: float
    y: float
    yaw_deg: float
    note: str = ""

    @property
    def pose(self) -> Pose2:
        return Pose2(self.x, self.y, math.radians(self.yaw_deg))


# Goals are driven in order, each from where the last one ended.
MISSIONS: dict[str, tuple[Goal, ...]] = {
    "lab": (
        Goal(4.0, 1.2, 0.0, "under the table"),
        Goal(6.5, 3.0, 90.0, "right of the table"),
        Goal(6.0, 5.6, 180.0, "behind the unmapped box at (6.0, 4.8)"),
        Goal(4.0, 4.6, -90.0, "above the table"),
        Goal(1.6, 4.85, 0.0, "past the unmapped chair leg at (1.6, 4.3)"),
        Goal(1.0, 1.8, -90.0, "behind the chair leg, seen from the far side"),
        Goal(6.8, 0.9, 45.0, "by the bin"),
        Goal(4.5, 4.8, 180.0, "round the unmapped box from below"),
        Goal(2.0, 1.0, 90.0, "left of the table"),
        Goal(1.0, 1.0, 0.0, "back at the start"),
    ),
    "flat": (
        Goal(5.0, 2.5, 0.0, "past the coffee table"),
        Goal(8.0, 2.8, 90.0, "bedroom, through the side door"),
        Goal(8.5, 6.0, 90.0, "hall, behind the unmapped bag at (8.5, 5.2)"),
        Goal(5.3, 5.0, 180.0, "bathroom, through the hall door"),
        Goal(5.3, 3.0, -90.0, "living room, through the bathroom door"),
        Goal(2.0, 5.5, 90.0, "kitchen"),
        Goal(7.8, 4.7, 0.0, "hall, by the bag"),
        Goal(9.0, 2.5, -90.0, "bedroom, back past the bag"),
        Goal(3.5, 0.8, 180.0, "living room, below the coffee table"),
        Goal(1.5, 2.5, 0.0, "back at the start"),
    ),
}


@dataclass(frozen=True, slots=True)
class Outcome:
    """One mission judged against the truth (errors in metres and radians)."""

    goal: Goal
    state: str
    message: str
    collisions: int
    error_m: float
    yaw_error_rad: float
    believed_error_m: float
    localization_error_m: float
    localization_yaw_error_rad: float
    duration_s: float
    shortest_m: float


class ShortestPath:
    """Shortest collision-free path lengths in the true world (map + obstacles).

    The robot's centre must keep its inscribed radius from every obstacle (a
    lower bound on any collision-free path of the square base); the planner's
    own search runs on that free space with no cost weighting, shortcut to
    any-angle segments.
    """

    def __init__(self, loaded: LoadedWorld, footprint: Footprint) -> None:
        grid = loaded.grid
        truth = loaded.world.occupancy_at(0.0)
        geometry = GridGeometry(
            resolution_m=grid.resolution_m,
            origin_x_m=grid.origin.x,
            origin_y_m=grid.origin.y,
            rows=truth.shape[0],
            cols=truth.shape[1],
        )
        costmap = GlobalCostmap(
            truth,
            geometry,
            footprint=footprint,
            occupied_threshold=50,
            obstacle_range_m=1.0,
            raytrace_range_m=1.0,
            inflation_radius_m=footprint.inscribed_radius_m,
            cost_scaling_factor=0.0,
        )
        self._costmap = costmap.costmap()
        self._planner = GlobalPlanner(GlobalPlannerConfig(cost_weight=0.0))

    def length_m(self, start: Pose2, goal: Pose2) -> float:
        """The path length, or NaN when the true world has no such path."""
        try:
            plan = self._planner.plan(self._costmap, start, goal)
        except PlanningError:
            return math.nan
        return polyline_length(plan.poses)


class _Record:
    """sim/truth, sim/collisions and nav/result as they arrive (Zenoh threads)."""

    def __init__(self, node) -> None:
        self.lock = threading.Lock()
        self.truth = []
        self.collisions = []
        self.results = []
        keys = node.keys
        node.subscribe(keys.sim_truth, lambda m: self._add(self.truth, m))
        node.subscribe(keys.sim_collisions, lambda m: self._add(self.collisions, m))
        node.subscribe(keys.nav_result, lambda m: self._add(self.results, m))

    def _add(self, store: list, message) -> None:
        with self.lock:
            store.append(message)
            if store is self.truth and len(store) > 4000:
                del store[:2000]

    def truth_at(self, stamp_ns: int) -> Pose2 | None:
        with self.lock:
            if not self.truth:
                return None
            best = min(self.truth, key=lambda m: abs(m.stamp_ns - stamp_ns))
        p = best.pose.pose.to_2d()
        return Pose2(p.x, p.y, p.yaw)

    def result_for(self, goal_id: str):
        with self.lock:
            return next((r for r in self.results if r.goal_id == goal_id), None)

    def collisions_since(self, stamp_ns: int) -> int:
        with self.lock:
            return sum(1 for c in self.collisions if c.stamp_ns >= stamp_ns)


class MissionError(RuntimeError):
    """The stack did not get ready, or a mission could not be sent."""


class MissionStack:
    """The whole stack on one world; ``navigate`` drives one goal.

    Use as a context manager. ``speed`` is the simulator's (× real time).
    """

    def __init__(
        self,
        world: str,
        run_dir: Path,
        *,
        speed: float,
        seed: int = 0,
        phone_port: int,
    ) -> None:
        self.run_dir = Path(run_dir)
        world_file = still_world(world, self.run_dir)
        self.loaded = load_world(world_file)
        start = self.loaded.start
        config = run_config(
            self.run_dir,
            phone_port,
            world=str(world_file),
            speed=speed,
            seed=seed,
            overlay=amcl_at(start.x, start.y, start.yaw, random_seed=seed),
        )
        self.config_path = config
        self.stack = Stack(
            [Part(s) for s in SERVICES],
            log_dir=self.run_dir,
            config=config,
            sim_time=True,
            own_router=True,
            start_timeout_s=120.0,
        )
        self.record: _Record | None = None
        self.tf = None

    def __enter__(self) -> MissionStack:
        self.stack.__enter__()
        try:
            node = self.stack.node
            self.record = _Record(node)
            self.tf = node.transforms(tolerance_s=0.5)
            self.localization = node.latest(node.keys.localization)
            node.publish(node.keys.map, to_message(self.loaded.grid))
            self._wait_localized(timeout_s=60.0)
        except BaseException:
            self.stack.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc_info) -> None:
        self.stack.__exit__(*exc_info)

    def believed(self, stamp_ns: int) -> Pose2 | None:
        """map → base_link (amcl ∘ fusion) at ``stamp_ns``, or None."""
        try:
            t = self.tf.lookup("map", "base_link", stamp_ns)
        except Exception:  # noqa: BLE001 - any lookup failure means "not yet"
            return None
        return t.pose2()

    def converged(self) -> bool:
        """amcl says converged, as the planner needs before it drives."""
        msg = self.localization.value
        return msg is not None and msg.state == "converged"

    def _wait_localized(self, timeout_s: float) -> None:
        """Until amcl says converged, on a pose near the truth."""
        node = self.stack.node
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.stack.check()
            now = node.clock.now_ns()
            truth = self.record.truth_at(now)
            belief = self.believed(now)
            if truth is not None and belief is not None and self.converged():
                if math.hypot(truth.x - belief.x, truth.y - belief.y) < 0.15:
                    return
            time.sleep(0.2)
        raise MissionError(
            f"no localized pose within {timeout_s:.0f} s\n{self.stack.logs()}"
        )

    def navigate(self, goal: Goal, shortest_m: float, limit_s: float) -> Outcome:
        """Send ``goal``, wait (up to ``limit_s`` of sim time) for its result.

        As an operator would, it waits up to 20 s for amcl to say converged
        (a dip in the fit after the last goal); then sends anyway, and a
        ``NotLocalized`` refusal counts as one.
        """
        node = self.stack.node
        clock = node.clock
        trusted_by = time.monotonic() + 20.0
        while not self.converged() and time.monotonic() < trusted_by:
            self.stack.check()
            time.sleep(0.2)
        sent_ns = clock.now_ns()
        target = goal.pose
        request = NavigateToPoseRequest(
            goal=PoseStamped(
                stamp_ns=sent_ns,
                frame_id="map",
                pose=Pose.planar(target.x, target.y, target.yaw),
            )
        )
        ready_by = time.monotonic() + 30.0
        while True:
            try:
                response = node.call(node.keys.navigate, request, timeout_s=10.0)
                break
            except ServiceUnavailable:
                # Alive, but its loop has not declared the queryable yet.
                if time.monotonic() > ready_by:
                    raise
                self.stack.check()
                time.sleep(0.5)
            except ServiceError as err:
                return self._refused(goal, str(err), sent_ns, shortest_m)
        goal_id = response.goal_id
        wall_deadline = time.monotonic() + 10.0 * limit_s + 60.0
        result = None
        while result is None:
            self.stack.check()
            result = self.record.result_for(goal_id)
            if result is not None:
                break
            if clock.now_ns() - sent_ns > limit_s * 1e9:
                node.call(node.keys.cancel, _cancel(goal_id), timeout_s=10.0)
                limit_s = math.inf
            if time.monotonic() > wall_deadline:
                raise MissionError(f"no nav/result for {goal_id}\n{self.stack.logs()}")
            time.sleep(0.05)
        # Judge the pose the robot comes to rest in, half a second later (and
        # wait a little longer, so the transforms at that stamp have come).
        settle_ns = result.stamp_ns + 500_000_000
        while clock.now_ns() < settle_ns + 300_000_000:
            self.stack.check()
            time.sleep(0.05)
        truth = self.record.truth_at(settle_ns)
        belief = self.believed(settle_ns) or Pose2(math.nan, math.nan, math.nan)
        return Outcome(
            goal=goal,
            state=result.state,
            message=result.message,
            collisions=self.record.collisions_since(sent_ns),
            error_m=math.hypot(target.x - truth.x, target.y - truth.y),
            yaw_error_rad=abs(math.remainder(target.yaw - truth.yaw, 2 * math.pi)),
            believed_error_m=result.final_error_m,
            localization_error_m=math.hypot(belief.x - truth.x, belief.y - truth.y),
            localization_yaw_error_rad=abs(
                math.remainder(belief.yaw - truth.yaw, 2 * math.pi)
            ),
            duration_s=(result.stamp_ns - sent_ns) * 1e-9,
            shortest_m=shortest_m,
        )

    def _refused(self, goal: Goal, why: str, sent_ns: int, shortest_m: float):
        """A goal the planner would not take (it saw its cell occupied)."""
        truth = self.record.truth_at(sent_ns)
        target = goal.pose
        return Outcome(
            goal=goal,
            state="refused",
            message=why,
            collisions=0,
            error_m=math.hypot(target.x - truth.x, target.y - truth.y),
            yaw_error_rad=abs(math.remainder(target.yaw - truth.yaw, 2 * math.pi)),
            believed_error_m=math.nan,
            localization_error_m=math.nan,
            localization_yaw_error_rad=math.nan,
            duration_s=0.0,
            shortest_m=shortest_m,
        )


def _cancel(goal_id: str):
    from schemas import CancelRequest

    return CancelRequest(goal_id=goal_id)


def reached(outcome: Outcome, xy_m: float, yaw_rad: float) -> bool:
    """Succeeded without touching anything, and really there (the truth)."""
    return (
        outcome.state == "succeeded"
        and outcome.collisions == 0
        and outcome.error_m <= xy_m
        and outcome.yaw_error_rad <= yaw_rad
    )


# A mission succeeds when the planner says so, nothing was touched, and the
# truth is within twice the planner's goal tolerances (5 cm, 3°): the rest is
# left to localization error.
SUCCESS_XY_M = 0.10
SUCCESS_YAW_RAD = math.radians(6.0)
# The full stack at 1.5-2x lagged on this shared 2-core machine (drivers'
# write timeouts, amcl 10-50 cm off); at 1x it keeps up (bench: ~4 min).
SPEED = 1.0


def run_world(
    world: str,
    goals: tuple[Goal, ...],
    run_dir: Path,
    progress: Progress,
    speed: float = SPEED,
    seed: int = 0,
) -> list[Outcome]:
    """Drive ``goals`` in order on ``world``; one outcome per goal."""
    from harness.stack import free_port
    from mecanav.config import load_config

    outcomes = []
    with MissionStack(
        world, run_dir, speed=speed, seed=seed, phone_port=free_port()
    ) as mission:
        robot = load_config(mission.config_path).robot
        body = Footprint(
            length_m=robot.footprint.length_m, width_m=robot.footprint.width_m
        )
        shortest = ShortestPath(mission.loaded, body)
        vmax = robot.limits.max_vel_x
        s = mission.loaded.start
        here = Pose2(s.x, s.y, s.yaw)
        for i, goal in enumerate(goals):
            length = shortest.length_m(here, goal.pose)
            limit_s = 30.0 + 4.0 * length / vmax
            t0 = time.monotonic()
            out = mission.navigate(goal, length, limit_s)
            progress(
                f"{world} {i + 1}/{len(goals)} ({goal.x:.1f}, {goal.y:.1f}, "
                f"{goal.yaw_deg:.0f}°) {goal.note}: {out.state} in "
                f"{out.duration_s:.1f} s (shortest {length:.2f} m), "
                f"error {100 * out.error_m:.1f} cm "
                f"{math.degrees(out.yaw_error_rad):.1f}° (localization "
                f"{100 * out.localization_error_m:.1f} cm "
                f"{math.degrees(out.localization_yaw_error_rad):.1f}°), "
                f"collisions {out.collisions}, wall {time.monotonic() - t0:.0f} s"
                + (f" [{out.message}]" if out.state != "succeeded" else "")
            )
            outcomes.append(out)
            truth = mission.record.truth_at(mission.stack.node.clock.now_ns())
            here = truth if truth is not None else goal.pose
    return outcomes


def metrics(outcomes: list[Outcome], max_speed: float) -> dict[str, Metric]:
    """docs/benchmarks.md's missions metrics (and the localization's share)."""
    ok = [reached(o, SUCCESS_XY_M, SUCCESS_YAW_RAD) for o in outcomes]
    done = [o for o in outcomes if o.state == "succeeded"]
    timed = [o for o in done if o.shortest_m > 0.05 and math.isfinite(o.shortest_m)]

    def median(values) -> float:
        values = [v for v in values if math.isfinite(v)]
        return float(statistics.median(values)) if values else math.nan

    return {
        "success_rate": Metric(
            value=sum(ok) / len(outcomes), unit="", target=0.95, better="higher"
        ),
        "collisions": Metric(
            value=float(sum(o.collisions for o in outcomes)),
            unit="",
            target=0,
            better="lower",
        ),
        "final_error_median_m": Metric(
            value=median(o.error_m for o in done), unit="m", target=0.03, better="lower"
        ),
        "final_yaw_error_median_deg": Metric(
            value=median(math.degrees(o.yaw_error_rad) for o in done),
            unit="deg",
            target=2.0,
            better="lower",
        ),
        "time_ratio_vs_shortest": Metric(
            value=median(o.duration_s / (o.shortest_m / max_speed) for o in timed),
            unit="",
        ),
        "final_error_max_m": Metric(
            value=max((o.error_m for o in done), default=math.nan), unit="m"
        ),
        "final_yaw_error_max_deg": Metric(
            value=max((math.degrees(o.yaw_error_rad) for o in done), default=math.nan),
            unit="deg",
        ),
        "believed_error_median_m": Metric(
            value=median(o.believed_error_m for o in done), unit="m"
        ),
        "localization_error_median_m": Metric(
            value=median(o.localization_error_m for o in done), unit="m"
        ),
        "localization_yaw_error_median_deg": Metric(
            value=median(math.degrees(o.localization_yaw_error_rad) for o in done),
            unit="deg",
        ),
        "missions": Metric(value=float(len(outcomes)), unit=""),
    }


def run(progress: Progress, speed: float = SPEED) -> dict[str, Metric]:
    """Every world's missions in turn, one stack per world, at ``speed``."""
    from mecanav.robot import RobotDescription

    outcomes: list[Outcome] = []
    t0 = time.monotonic()
    # Kept: each service's log is what explains a failed mission.
    logs = Path(tempfile.mkdtemp(prefix="mecanav-missions-"))
    for world, goals in MISSIONS.items():
        run_dir = logs / world
        run_dir.mkdir()
        progress(f"{world}: starting the stack at {speed:g}× real time")
        outcomes += run_world(world, goals, run_dir, progress, speed=speed)
    progress(
        f"{len(outcomes)} missions in {time.monotonic() - t0:.0f} s wall time; "
        f"the services' logs are in {logs}"
    )
    return {
        **metrics(outcomes, RobotDescription().limits.max_vel_x),
        "speed": Metric(value=speed, unit="x"),
    }
