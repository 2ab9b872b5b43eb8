"""``mecanav goal``: send the robot to a pose, or along a list of waypoints.

A goal goes to the planner's navigate queryable, as the console's goal drag
does. With ``--wait`` (always, for waypoints) it prints the planner's
progress and ends with its result: exit 0 when every goal succeeded, 1 when
one failed or was cancelled, 3 when the planner went away. Ctrl-C while
waiting cancels the goal it waits for.

A waypoints file is TOML, one ``[[waypoints]]`` table per goal, in order::

    [[waypoints]]
    x = 1.5            # metres, in the map frame
    y = 0.0
    yaw_deg = 90.0
    xy_tolerance_m = 0.10     # optional: the planner's own by default
    yaw_tolerance_deg = 5.0   # optional
"""

from __future__ import annotations

import logging
import math
import queue
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import msgspec

from mecanav.runtime import Node, ServiceError
from schemas import (
    CancelRequest,
    NavigateToPoseRequest,
    NavResult,
    NavStatus,
    Pose,
    PoseStamped,
)

log = logging.getLogger(__name__)

_ENDED = ("succeeded", "failed", "cancelled")
# How often the wait checks that the planner is still alive.
LIVELINESS_PERIOD_S = 1.0


class Waypoint(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """One goal pose in the map frame, with optional tolerances (0: the planner's)."""

    x: float
    y: float
    yaw_deg: float = 0.0
    xy_tolerance_m: Annotated[float, msgspec.Meta(ge=0)] = 0.0
    yaw_tolerance_deg: Annotated[float, msgspec.Meta(ge=0)] = 0.0


class _WaypointsFile(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    waypoints: list[Waypoint]


class WaypointsError(ValueError):
    """A waypoints file that cannot be used, naming the file and the fault."""


def load_waypoints(path: Path) -> list[Waypoint]:
    """The waypoints of a TOML file, in order; ``WaypointsError`` if broken."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise WaypointsError(f"{path}: cannot read: {err}") from err
    try:
        parsed = msgspec.convert(tomllib.loads(text), _WaypointsFile)
    except (tomllib.TOMLDecodeError, ValueError) as err:
        # ValueError: tomllib's integers beyond Python's digit limit.
        raise WaypointsError(f"{path}: {err}") from err
    except msgspec.ValidationError as err:
        raise WaypointsError(f"{path}: {err}") from err
    if not parsed.waypoints:
        raise WaypointsError(f"{path}: expected at least one [[waypoints]] table")
    bad = [
        i
        for i, w in enumerate(parsed.waypoints)
        if not all(map(math.isfinite, (w.x, w.y, w.yaw_deg)))
    ]
    if bad:
        raise WaypointsError(
            f"{path}: waypoint {bad[0] + 1}: expected finite x, y and yaw_deg"
        )
    return parsed.waypoints


@dataclass
class _Progress:
    """What the wait has heard from the planner about one goal."""

    goal_id: str = ""
    last_line: str = ""


def send_goals(
    node: Node, waypoints: list[Waypoint], wait: bool, frame_id: str = "map"
) -> int:
    """Send each waypoint in turn; wait for each result when ``wait`` (or when
    there are several). Returns the exit code described in the module doc."""
    results: queue.Queue[NavResult] = queue.Queue()
    statuses: queue.Queue[NavStatus] = queue.Queue()
    # Subscribed before the first request: a goal may end before call returns.
    node.subscribe(node.keys.nav_result, results.put)
    node.subscribe(node.keys.nav_status, statuses.put)
    wait = wait or len(waypoints) > 1
    for number, waypoint in enumerate(waypoints, start=1):
        label = f"goal {number}/{len(waypoints)}" if len(waypoints) > 1 else "goal"
        try:
            goal_id = _send(node, waypoint, frame_id)
        except ServiceError as err:
            log.error("%s refused: %s", label, err)  # err's text starts with its code
            return 3 if err.code in ("Unavailable", "Timeout") else 1
        print(
            f"{label} {goal_id}: ({waypoint.x:.2f}, {waypoint.y:.2f}) m, "
            f"{waypoint.yaw_deg:.1f}°",
            flush=True,
        )
        if not wait:
            continue
        code = _wait(node, goal_id, label, results, statuses)
        if code:
            return code
    return 0


def _send(node: Node, waypoint: Waypoint, frame_id: str) -> str:
    request = NavigateToPoseRequest(
        goal=PoseStamped(
            stamp_ns=node.clock.now_ns(),
            frame_id=frame_id,
            pose=Pose.planar(waypoint.x, waypoint.y, math.radians(waypoint.yaw_deg)),
        ),
        xy_tolerance_m=waypoint.xy_tolerance_m,
        yaw_tolerance_rad=math.radians(waypoint.yaw_tolerance_deg),
    )
    return node.call(node.keys.navigate, request, timeout_s=10.0).goal_id


def _wait(
    node: Node,
    goal_id: str,
    label: str,
    results: queue.Queue[NavResult],
    statuses: queue.Queue[NavStatus],
) -> int:
    """Print progress until ``goal_id``'s result; cancel it on Ctrl-C."""
    progress = _Progress(goal_id=goal_id)
    planner = node.keys.alive("planner")
    while True:
        if node.stopping:
            _cancel(node, goal_id)
            return 130
        _print_status(statuses, progress)
        try:
            result = results.get(timeout=LIVELINESS_PERIOD_S)
        except queue.Empty:
            if planner not in node.alive(planner):
                log.error(
                    "%s: the planner is gone; the goal's outcome is unknown", label
                )
                return 3
            continue
        if result.goal_id != goal_id:
            continue
        _print_status(statuses, progress)
        print(
            f"{label} {result.state}: final error {result.final_error_m * 100:.1f} cm, "
            f"{math.degrees(result.final_yaw_error_rad):.1f}°"
            + (
                f" ({result.error_code}: {result.message})" if result.error_code else ""
            ),
            flush=True,
        )
        return 0 if result.state == "succeeded" else 1


def _print_status(statuses: queue.Queue[NavStatus], progress: _Progress) -> None:
    """Print the newest status of the goal when its line changed."""
    while True:
        try:
            status = statuses.get_nowait()
        except queue.Empty:
            return
        if status.goal_id != progress.goal_id or status.state in _ENDED:
            continue  # an ended goal's line is the result's
        line = f"  {status.state}, {status.distance_remaining_m:.1f} m to go" + (
            f", recovery {status.recoveries}" if status.recovering else ""
        )
        if line != progress.last_line:
            print(line, flush=True)
            progress.last_line = line


def _cancel(node: Node, goal_id: str) -> None:
    try:
        node.call(node.keys.cancel, CancelRequest(goal_id=goal_id), timeout_s=2.0)
    except ServiceError as err:
        log.error("could not cancel goal %s: %s", goal_id, err)
        return
    print(f"goal {goal_id} cancelled", flush=True)
