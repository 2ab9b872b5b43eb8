"""``mecanav bench soak``: the whole stack in the simulator, mission after mission.

sim (firmware in the loop) + base_driver + lidar + imu_bridge + fusion +
amcl + planner, each its own process on loopback in sim time, in the lab
world (a chair and a walking person that are not in the map). The bench
node is the Zenoh router and the map server: it publishes the world's map,
starts AMCL at the world's start pose, then sends random reachable goals to
``nav/navigate`` one after another until ``sim_hours`` of simulated time
have passed. It reports:

- ``sim_hours``: simulated time of missions;
- ``missions``: goals reached (``missions_failed``: aborted or timed out);
- ``collisions``: contacts on ``sim/collisions`` the robot drove into, one
  per episode (messages less than a second apart are the same contact);
  ``struck_at_rest``: episodes where a moving obstacle (the walking person)
  walked into the robot standing still (``robot_speed_m_s`` below
  ``AT_REST_M_S``), which no planner without a model of moving obstacles
  can avoid;
- ``rss_growth_percent_max``: the largest growth of any service's resident
  memory (``VmRSS`` of ``/proc/<pid>/status``, read every ``RSS_SAMPLE_S``
  of wall time) from the first tenth of the run after the first mission
  (every service has then localized, planned and driven once, so its buffers
  exist) to the last tenth, each the median of its readings: a single
  reading lands on whatever a planning cycle holds at that instant (the
  planner's heap swings by 30 MB within a minute), a window's median shows
  whether the level moves; ``rss_peak_mib_max`` is the highest single
  reading, and the progress lines give every service's start, warm, end and
  peak;
- ``dropped_messages``: every counter named ``dropped`` or ``lost`` in the
  services' last ``status/*`` (fusion's per-sensor drops, the lidar's
  dropped revolutions …), the serial frames base_driver dropped (CRC, bad,
  oversized; ``base/state``), and the payloads the bench node could not
  decode.

Goals lie on free map cells at least ``CLEARANCE_M`` from any wall or fixed
extra obstacle, in the start's connected region, at least
``MIN_GOAL_DISTANCE_M`` from the robot. ``SPEED`` is the fastest the stack
keeps up with on a small machine (the planner and AMCL must not lag the
simulated clock); progress lines give the achieved real-time factor.
"""

from __future__ import annotations

import math
import random
import statistics
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import ndimage

from harness.sim_config import DRIVERS, amcl_at, run_config
from harness.stack import Part, Stack, free_port
from mecanav.benchmark import Metric, Progress
from mecanav.mapfile import to_message
from mecanav.runtime import Node, ServiceError
from schemas import (
    CancelRequest,
    Diagnostics,
    NavigateToPoseRequest,
    NavResult,
    Pose,
    PoseStamped,
)
from services.sim.worlds import LoadedWorld, load_world, read_world_file

WORLD = "lab"
SPEED = 2.0
SEED = 0
PARTS = ("sim", *DRIVERS, "fusion", "amcl", "planner")
CLEARANCE_M = 0.5
MIN_GOAL_DISTANCE_M = 1.0
MISSION_TIMEOUT_S = 180.0
COLLISION_GAP_NS = 1_000_000_000
AT_REST_M_S = 0.02
READY_TIMEOUT_S = 120.0
PROGRESS_EVERY_S = 60.0
RSS_SAMPLE_S = 5.0
RSS_WINDOW_FRACTION = 0.1


def goal_cells(loaded: LoadedWorld) -> np.ndarray:
    """``(n, 2)`` map-frame points a goal may be: free, clear, reachable."""
    grid = loaded.grid
    res = grid.resolution_m
    free = grid.cells == 0
    clear = ndimage.distance_transform_edt(free) * res >= CLEARANCE_M
    rows, cols = np.indices(grid.cells.shape)
    xs = grid.origin.x + (cols + 0.5) * res
    ys = grid.origin.y + (rows + 0.5) * res
    spec = read_world_file(loaded.path)
    for x, y, r in [
        *((b.x, b.y, math.hypot(b.length_m, b.width_m) / 2) for b in spec.boxes),
        *((c.x, c.y, c.radius_m) for c in spec.circles),
    ]:
        clear &= np.hypot(xs - x, ys - y) >= r + CLEARANCE_M
    regions, _ = ndimage.label(clear)
    start = loaded.start
    dist = np.where(clear, np.hypot(xs - start.x, ys - start.y), np.inf)
    nearest = np.unravel_index(np.argmin(dist), dist.shape)
    mine = regions == regions[nearest]
    return np.column_stack([xs[mine], ys[mine]])


def service_rss_kb() -> dict[str, int]:
    """Resident memory of each ``mecanav run <service>`` child of this process."""
    rss = {}
    for task in Path("/proc/self/task").iterdir():
        try:
            children = (task / "children").read_text().split()
        except OSError:
            continue
        for pid in children:
            try:
                argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
                status = Path(f"/proc/{pid}/status").read_text()
            except OSError:
                continue
            if b"run" not in argv:
                continue
            service = argv[argv.index(b"run") + 1].decode()
            for line in status.splitlines():
                if line.startswith("VmRSS:"):
                    rss[service] = int(line.split()[1])
    return rss


class RssSampler:
    """Every service's resident memory, read every ``RSS_SAMPLE_S`` of wall time."""

    def __init__(self) -> None:
        self.samples: list[dict[str, int]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="rss", daemon=True)

    def __enter__(self) -> RssSampler:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()

    def _run(self) -> None:
        while not self._stop.wait(RSS_SAMPLE_S):
            self.samples.append(service_rss_kb())

    def mark(self) -> int:
        """The index the next reading will have (where a window starts)."""
        return len(self.samples)

    def window_kb(self, first: int, last: int) -> dict[str, float]:
        """Each service's median reading among ``samples[first:last]``."""
        window = self.samples[first:last]
        services = {s for sample in window for s in sample}
        return {s: statistics.median(x[s] for x in window if s in x) for s in services}

    def peak_kb(self) -> dict[str, int]:
        peaks: dict[str, int] = {}
        for sample in self.samples:
            for service, kb in sample.items():
                peaks[service] = max(peaks.get(service, 0), kb)
        return peaks


@dataclass
class Watch:
    """What the bench reads off the network (Zenoh threads)."""

    lock: threading.Lock = field(default_factory=threading.Lock)
    results: dict[str, NavResult] = field(default_factory=dict)
    collision_episodes: int = 0
    struck_at_rest: int = 0
    last_collision_ns: int = -COLLISION_GAP_NS
    status: dict[str, dict[str, float]] = field(default_factory=dict)
    pose: tuple[float, float] | None = None

    def attach(self, node: Node) -> None:
        keys = node.keys
        node.subscribe(keys.nav_result, self._result)
        node.subscribe(keys.sim_collisions, self._collision)
        node.subscribe(keys.amcl_pose, self._pose)
        node.subscribe(keys.base_state, self._base_state)
        for service in PARTS:
            node.subscribe(keys.status(service), self._status)

    def _result(self, msg: NavResult) -> None:
        with self.lock:
            self.results[msg.goal_id] = msg

    def _collision(self, msg) -> None:
        with self.lock:
            if msg.stamp_ns - self.last_collision_ns >= COLLISION_GAP_NS:
                if msg.robot_speed_m_s < AT_REST_M_S:
                    self.struck_at_rest += 1
                else:
                    self.collision_episodes += 1
            self.last_collision_ns = msg.stamp_ns

    def _pose(self, msg) -> None:
        with self.lock:
            p = msg.pose.pose.position
            self.pose = (p.x, p.y)

    def _status(self, msg: Diagnostics) -> None:
        with self.lock:
            self.status[msg.service] = dict(msg.values)

    def _base_state(self, msg) -> None:
        link = msg.stats
        lost = link.crc_errors + link.bad_frames + link.oversized_frames
        with self.lock:
            self.status["base_state"] = {"frames_dropped": float(lost)}

    def drops(self) -> dict[str, float]:
        """The non-zero drop counters, by ``service.counter``."""
        with self.lock:
            return {
                f"{service}.{name}": v
                for service, values in self.status.items()
                for name, v in values.items()
                if v and (name.endswith(("dropped", "lost")) or "dropped_" in name)
            }


def _config(run_dir: Path, loaded: LoadedWorld) -> Path:
    start = loaded.start
    return run_config(
        run_dir,
        free_port(),
        world=WORLD,
        speed=SPEED,
        seed=SEED,
        overlay=amcl_at(start.x, start.y, start.yaw),
    )


def _wait(stack: Stack, ready, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not ready():
        stack.check()
        if time.monotonic() > deadline:
            raise RuntimeError(f"soak: {what} within {timeout_s:.0f} s\n{stack.logs()}")
        time.sleep(0.1)


def _mission(
    node: Node, stack: Stack, watch: Watch, goal: tuple[float, float], yaw: float
) -> str:
    """Send one goal and wait (in sim time) for its result: its state."""
    now = node.clock.now_ns()
    request = NavigateToPoseRequest(
        goal=PoseStamped(stamp_ns=now, frame_id="map", pose=Pose.planar(*goal, yaw))
    )
    try:
        goal_id = node.call(node.keys.navigate, request, timeout_s=10.0).goal_id
    except ServiceError as err:
        return f"refused ({err.code})"
    deadline = now + round(MISSION_TIMEOUT_S * 1e9)
    while node.clock.now_ns() < deadline:
        stack.check()
        with watch.lock:
            result = watch.results.get(goal_id)
        if result is not None:
            if result.error_code:
                return f"{result.state} ({result.error_code})"
            return result.state
        time.sleep(0.05)
    try:
        node.call(node.keys.cancel, CancelRequest(goal_id=goal_id), timeout_s=5.0)
    except ServiceError:
        pass
    return "timed out"


def _growth(before: dict[str, int], after: dict[str, int]) -> dict[str, float]:
    return {
        s: 100.0 * (after[s] - before[s]) / before[s]
        for s in before
        if s in after and before[s] > 0
    }


def run(progress: Progress, sim_hours: float = 1.0) -> dict[str, Metric]:
    if sim_hours <= 0:
        raise ValueError(f"soak: --sim-hours must be above 0, got {sim_hours}")
    loaded = load_world(WORLD)
    goals = goal_cells(loaded)
    rng = random.Random(SEED)
    # Kept: the services' logs explain the failed missions.
    run_dir = Path(tempfile.mkdtemp(prefix="mecanav-soak-"))
    config = _config(run_dir, loaded)
    parts = [Part(p) for p in PARTS]
    progress(
        f"soak: starting {', '.join(PARTS)} at ×{SPEED:g} in {WORLD}, logs in {run_dir}"
    )
    with (
        Stack(
            parts,
            log_dir=run_dir,
            config=config,
            sim_time=True,
            own_router=True,
            start_timeout_s=READY_TIMEOUT_S,
        ) as stack,
        RssSampler() as rss,
    ):
        node = stack.node
        watch = Watch()
        watch.attach(node)
        node.publish(node.keys.map, to_message(loaded.grid))
        _wait(stack, lambda: watch.pose is not None, READY_TIMEOUT_S, "amcl/pose")
        rss_start = service_rss_kb()
        wall_start, sim_start = time.monotonic(), node.clock.now_ns()
        sim_end = sim_start + round(sim_hours * 3600e9)
        outcomes: dict[str, int] = {}
        warm_at: int | None = None
        last_progress = wall_start
        while node.clock.now_ns() < sim_end:
            here = watch.pose or (loaded.start.x, loaded.start.y)
            far = goals[np.hypot(*(goals - here).T) >= MIN_GOAL_DISTANCE_M]
            x, y = far[rng.randrange(len(far))]
            state = _mission(
                node,
                stack,
                watch,
                (float(x), float(y)),
                rng.uniform(-math.pi, math.pi),
            )
            outcomes[state] = outcomes.get(state, 0) + 1
            warm_at = rss.mark() if warm_at is None else warm_at
            if time.monotonic() - last_progress >= PROGRESS_EVERY_S:
                last_progress = time.monotonic()
                sim_s = (node.clock.now_ns() - sim_start) * 1e-9
                progress(
                    f"soak: {sim_s / 3600:.3f} sim h in "
                    f"{last_progress - wall_start:.0f} s wall "
                    f"(×{sim_s / (last_progress - wall_start):.2f}), {outcomes}, "
                    f"collisions {watch.collision_episodes}, "
                    f"struck at rest {watch.struck_at_rest}"
                )
        sim_s = (node.clock.now_ns() - sim_start) * 1e-9
        wall_s = time.monotonic() - wall_start
        rss.samples.append(service_rss_kb())
        drops = watch.drops()
        dropped = sum(drops.values()) + sum(node.malformed.values())
    end = len(rss.samples)
    warm_at = min(warm_at or 0, end - 1)
    span = max(1, round(RSS_WINDOW_FRACTION * (end - warm_at)))
    rss_warm = rss.window_kb(warm_at, warm_at + span)
    rss_end = rss.window_kb(end - span, end)
    peak = rss.peak_kb()
    growth = _growth(rss_warm, rss_end)
    for service in sorted(growth):
        progress(
            f"soak: {service} RSS {rss_start.get(service, 0) / 1024:.1f} (up) → "
            f"{rss_warm[service] / 1024:.1f} (warm) → "
            f"{rss_end[service] / 1024:.1f} MiB (end, medians of {span} readings): "
            f"{growth[service]:+.1f} %; peak {peak[service] / 1024:.1f} MiB"
        )
    progress(f"soak: dropped {drops or 'nothing'}, malformed {node.malformed}")
    progress(f"soak: outcomes {outcomes}, ×{sim_s / wall_s:.2f} real time")
    succeeded = outcomes.get("succeeded", 0)
    return {
        "sim_hours": Metric(value=sim_s / 3600, unit="h", target=1.0, better="higher"),
        "missions": Metric(value=succeeded, unit="count", better="higher"),
        "missions_failed": Metric(
            value=sum(outcomes.values()) - succeeded, unit="count", better="lower"
        ),
        "collisions": Metric(
            value=watch.collision_episodes, unit="count", target=0, better="lower"
        ),
        "struck_at_rest": Metric(
            value=watch.struck_at_rest, unit="count", better="lower"
        ),
        "rss_growth_percent_max": Metric(
            value=max(growth.values(), default=math.nan),
            unit="%",
            target=10.0,
            better="lower",
        ),
        "rss_peak_mib_max": Metric(
            value=max(peak.values(), default=0) / 1024, unit="MiB", better="lower"
        ),
        "dropped_messages": Metric(value=dropped, unit="count", better="lower"),
        "real_time_factor": Metric(value=sim_s / wall_s, unit="x", better="higher"),
    }
