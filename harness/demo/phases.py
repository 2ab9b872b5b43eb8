"""The demo's four phases: explore, save the map, localize, navigate."""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from mecanav.config import MecanavConfig
from mecanav.mapfile import load_map, to_message
from mecanav.runtime import Node, ServiceError
from mecanav.se2 import Pose2, wrap_angle
from schemas import (
    GlobalLocalizationRequest,
    NavigateToPoseRequest,
    OccupancyGrid,
    Pose,
    PoseStamped,
    SaveMapRequest,
    SpawnObstacle,
    Twist,
    TwistStamped,
    Vector3,
)
from schemas.frames import MAP

from .errors import DemoError
from .frames import MapFrame
from .recorder import Recorder
from .scenario import Goal, Scenario
from .services import DemoStack

log = logging.getLogger(__name__)

CMD_PERIOD_NS = 50_000_000


def sim_s(node: Node) -> float:
    return node.clock.now_ns() / 1e9


def sleep_sim(node: Node, seconds: float) -> None:
    node.clock.sleep_until(
        node.clock.now_ns() + round(seconds * 1e9), threading.Event()
    )


def explore(
    config: MecanavConfig, stack: DemoStack, budget_s: float, min_free_m2: float,
    passes: int, progress,
) -> float:  # fmt: skip
    """Phase 1: ``mecanav explore`` in a child process, ``passes`` times at most,
    each after a turn on the spot. The first turn waits until SLAM's map shows
    ``min_free_m2`` of free space (the first scans leave free cells below the
    free threshold: a map with no frontier); a later one looks round where the
    last pass gave up, which often shows frontiers it could not reach (and the
    new pass forgets the frontiers it abandoned). A pass that finds no
    frontier at all ends the phase. A line of progress at least every
    ``PROGRESS_PERIOD_S`` (a pass runs for minutes). Sim seconds it took."""
    node = stack.node
    started = sim_s(node)
    latest = node.latest(node.keys.map)
    status = node.latest(node.keys.status("explore"))
    free_below = config.explore.free_threshold

    def progress_line() -> str:
        grid = latest.value
        free_m2 = 0.0 if grid is None else free_area_m2(grid, free_below)
        return (
            f"  exploring: {sim_s(node) - started:.0f} of {budget_s:.0f} s "
            f"(sim), {free_m2:.0f} m² mapped free"
        )

    with repeating(PROGRESS_PERIOD_S, lambda: progress(progress_line())):
        for n in range(passes):
            turn_started = sim_s(node)
            while sim_s(node) - started < budget_s:
                stack.check()
                grid = latest.value
                turned = sim_s(node) - turn_started > (2 * math.pi / 0.6 if n else 0.0)
                if grid is not None and turned:
                    if free_area_m2(grid, free_below) >= min_free_m2:
                        break
                _drive(node, 0.0, 0.0, 0.6)
            _drive(node, 0.0, 0.0, 0.0)
            left_s = budget_s - (sim_s(node) - started)
            if left_s < 1.0:
                break
            before = status.value
            log_name = f"explore-{n + 1}"
            code = stack.run_to_end(
                "explore", ["explore", "--budget", f"{left_s:.0f}"], log_name
            )
            if code != 0:
                raise DemoError(
                    f"mecanav explore exited with code {code}\n{stack.log(log_name)}"
                )
            deadline = time.monotonic() + 5.0  # its last status, on its way to us
            while status.value is before and time.monotonic() < deadline:
                time.sleep(0.05)
            values = {} if status.value is None else status.value.values
            reached = int(values.get("frontiers_reached", 0))
            abandoned = int(values.get("abandoned", 0))
            progress(
                f"  exploration pass {n + 1}: {reached} frontiers reached, "
                f"{abandoned} abandoned"
            )
            if reached == 0 and abandoned == 0:
                break
    return sim_s(node) - started


# Phase 1 says how it goes at least this often (wall seconds): a pass of
# `mecanav explore` runs for minutes without a word of its own.
PROGRESS_PERIOD_S = 10.0


def free_area_m2(grid: OccupancyGrid, free_below: int) -> float:
    """The area of the grid's known cells below ``free_below`` (m²)."""
    cells = grid.cells_array
    return float(((cells >= 0) & (cells < free_below)).sum()) * grid.resolution_m**2


@contextlib.contextmanager
def repeating(period_s: float, action: Callable[[], None]) -> Iterator[None]:
    """Call ``action`` every ``period_s`` wall seconds, on a thread of its own,
    while the ``with`` block runs (its work may block for minutes)."""
    stop = threading.Event()

    def run() -> None:
        while not stop.wait(period_s):
            action()

    thread = threading.Thread(target=run, name="progress", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


def save_map(node: Node) -> Path:
    """Phase 2: SLAM writes ``map.yaml`` + ``map.pgm`` in its files_dir
    (the demo's output folder)."""
    try:
        response = node.call(
            node.keys.save_map, SaveMapRequest(path="map"), timeout_s=30
        )
    except ServiceError as err:
        raise DemoError(f"save the map: {err}") from err
    return Path(response.yaml_path)


@dataclass
class Localization:
    converged: bool
    error_m: float
    yaw_error_deg: float
    time_s: float


def localize(
    stack: DemoStack, recorder: Recorder, frame: MapFrame, map_yaml: Path,
    timeout_s: float, settle_s: float,
) -> Localization:  # fmt: skip
    """Phase 3: SLAM off, AMCL on the saved map from no initial pose, turn until
    it converges and ``settle_s`` longer (the cloud keeps narrowing); the error
    is AMCL's pose against the truth at its stamp."""
    node = stack.node
    stack.stop("slam")
    node.publish(node.keys.map, to_message(load_map(map_yaml), node.clock.now_ns()))
    stack.start("amcl")
    _global_localization(node, timeout_s=30.0)
    with recorder.lock:
        recorder.amcl_converged = False
    started = sim_s(node)
    converged_at = None
    # Turn on the spot (safe anywhere), reversing every half turn so the
    # robot ends roughly facing where it started.
    while sim_s(node) - started < timeout_s:
        stack.check()
        elapsed = sim_s(node) - started
        wz = 0.6 if int(elapsed / 6.0) % 2 == 0 else -0.6
        with recorder.lock:
            converged = recorder.amcl_converged
        if converged and converged_at is None:
            converged_at = sim_s(node)
        if converged_at is not None and sim_s(node) - converged_at > settle_s:
            break
        _drive(node, 0.0, 0.0, wz)
    _drive(node, 0.0, 0.0, 0.0)
    sleep_sim(node, 2.0)
    error_m, yaw_deg = amcl_error(recorder, frame)
    return Localization(
        converged=converged_at is not None,
        error_m=error_m,
        yaw_error_deg=yaw_deg,
        time_s=(converged_at or sim_s(node)) - started,
    )


def _global_localization(node: Node, timeout_s: float) -> None:
    """Ask AMCL to search the whole map, once it has the latched map."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            node.call(
                node.keys.global_localization, GlobalLocalizationRequest(), timeout_s=20
            )
            return
        except ServiceError as err:
            if err.code not in ("NoMap", "Unavailable") or time.monotonic() > deadline:
                raise DemoError(f"amcl global localization: {err}") from err
        time.sleep(0.5)


def amcl_error(recorder: Recorder, frame: MapFrame) -> tuple[float, float]:
    """The latest AMCL pose's position (m) and yaw (°) error against the truth."""
    with recorder.lock:
        if not recorder.amcl:
            return math.inf, math.inf
        stamp, x, y, yaw = recorder.amcl[-1]
    est = frame.to_world(Pose2(x, y, yaw))
    truth = recorder.truth_at(stamp)
    return (
        math.hypot(est.x - truth.x, est.y - truth.y),
        abs(math.degrees(wrap_angle(est.yaw - truth.yaw))),
    )


def _drive(node: Node, vx: float, vy: float, wz: float) -> None:
    node.publish(
        node.keys.cmd_vel,
        TwistStamped(
            stamp_ns=node.clock.now_ns(),
            frame_id="base_link",
            twist=Twist(linear=Vector3(x=vx, y=vy), angular=Vector3(z=wz)),
        ),
    )
    node.clock.sleep_until(node.clock.now_ns() + CMD_PERIOD_NS, threading.Event())


@dataclass
class GoalOutcome:
    goal: Goal
    state: str
    time_s: float
    error_m: float
    yaw_error_deg: float
    message: str


def navigate(
    stack: DemoStack, recorder: Recorder, frame: MapFrame, scenario: Scenario,
    goal_timeout_s: float, progress,
) -> list[GoalOutcome]:  # fmt: skip
    """Phase 4: each goal in turn, spawning the boxes meant to block its way."""
    node = stack.node
    outcomes = []
    for i, goal in enumerate(scenario.goals):
        for spawn in (s for s in scenario.spawns if s.before_goal == i):
            node.publish(
                node.keys.sim_spawn,
                SpawnObstacle(
                    stamp_ns=node.clock.now_ns(), frame_id="map", shape="box",
                    x=spawn.x, y=spawn.y, yaw=spawn.yaw,
                    length_m=spawn.length_m, width_m=spawn.width_m,
                ),
            )  # fmt: skip
            progress(f"  a box appears at ({spawn.x:.1f}, {spawn.y:.1f})")
        sleep_sim(node, 1.0)
        outcome = _go(stack, recorder, frame, goal, goal_timeout_s)
        progress(
            f"  goal {i + 1}/{len(scenario.goals)} {goal.name}: {outcome.state} in "
            f"{outcome.time_s:.0f} s, {outcome.error_m * 100:.1f} cm, "
            f"{outcome.yaw_error_deg:.1f}°"
            + (f" ({outcome.message})" if outcome.state != "succeeded" else "")
        )
        outcomes.append(outcome)
    return outcomes


def _go(
    stack: DemoStack, recorder: Recorder, frame: MapFrame, goal: Goal,
    timeout_s: float,
) -> GoalOutcome:  # fmt: skip
    node = stack.node
    target = frame.to_map(Pose2(goal.x, goal.y, goal.yaw))
    # The planner drives only on a converged pose: after a dip in amcl's fit
    # at the last goal, wait for it as an operator would (bounded).
    trusted_by = sim_s(node) + 10.0
    while sim_s(node) < trusted_by:
        with recorder.lock:
            if recorder.amcl_converged:
                break
        stack.check()
        time.sleep(0.1)
    started = sim_s(node)
    request = NavigateToPoseRequest(
        goal=PoseStamped(
            stamp_ns=node.clock.now_ns(),
            frame_id=MAP,
            pose=Pose.planar(target.x, target.y, target.yaw),
        )
    )
    try:
        response = node.call(node.keys.navigate, request, timeout_s=10)
    except ServiceError as err:
        truth = recorder.latest_truth()
        return GoalOutcome(
            goal=goal,
            state="rejected",
            time_s=0.0,
            error_m=math.hypot(truth.x - goal.x, truth.y - goal.y),
            yaw_error_deg=abs(math.degrees(wrap_angle(truth.yaw - goal.yaw))),
            message=str(err),  # "<code>: <message>"
        )
    state, message = "timeout", f"no result within {timeout_s:.0f} s"
    while sim_s(node) - started < timeout_s:
        stack.check()
        with recorder.lock:
            result = recorder.results.get(response.goal_id)
        if result is not None:
            state, message = result.state, result.message
            break
        time.sleep(0.1)
    elapsed = sim_s(node) - started
    sleep_sim(node, 0.5)
    truth = recorder.latest_truth()
    return GoalOutcome(
        goal=goal,
        state=state,
        time_s=elapsed,
        error_m=math.hypot(truth.x - goal.x, truth.y - goal.y),
        yaw_error_deg=abs(math.degrees(wrap_angle(truth.yaw - goal.yaw))),
        message=message,
    )
