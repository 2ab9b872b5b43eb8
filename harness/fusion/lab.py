"""The lab loop in the simulator: the real stack driven round the central table.

sim (lab map, firmware in the loop) + base_driver + imu_bridge + lidar +
fusion, each ``mecanav run <service>`` with the stack's simulation config
(``config/sim.toml``: Appendix D and the lidar's scan odometry) on a private
router (:class:`harness.stack.Stack`), all on the simulator's clock. This
process drives: every 50 ms of simulated time it reads ``sim/truth`` and
sends the ``cmd_vel`` that steers the robot along the plan — a waypoint chase
with the heading blended along each leg, so the robot strafes and turns while
it drives, as a mecanum base does. It records ``odom`` (fused),
``odom/wheel`` (wheels + MPU yaw), the phone's ``imu/phone`` and
``sim/truth`` and scores each estimate with
:func:`~harness.fusion.evaluation.start_aligned_errors` from the moment
the robot sets off: the fused ``odom``; Appendix D alone (wheel odometry and
the phone, no lidar), the same run's inputs replayed in their arrival order
through the same filter (:func:`replay_without_lidar`; replayed with its
own config, a recorded run came back 0.1063 m from the start, as it had
live, and within 1.5 mm of its path RMSE, the node publishing at its ticks
and the replay after each sample); the wheel
odometry; and the wheel odometry's velocities with the true heading
(:func:`~harness.fusion.evaluation.true_heading_return_error`): the
return error slip leaves with a perfect heading.

The plan (:class:`LoopPlan`): from the world's start at (1, 1) to the
table's south-west corner, ``laps`` times anticlockwise round the lab's
central table (the map's 2.8–5.2 × 2.4–3.6 m solid) 0.5 m clear of it —
forwards along the south side, strafing left while turning a quarter along
the east side, forwards along the north side, strafing again while turning
along the west side, one full turn a lap — and back to the start.

The world is the lab's map and its static clutter; the walking person of
``lab.toml`` is left out, because its beat (y = 4.6 m) crosses the loop's
north side and a collision would score the collision, not the odometry.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import msgspec
import numpy as np

from harness.fusion.evaluation import (
    PathErrors,
    PlanarPath,
    TruthPath,
    start_aligned_errors,
    true_heading_return_error,
)
from harness.sim_config import run_config
from harness.stack import Part, Stack, free_port
from mecanav.benchmark import Progress
from mecanav.config import load_config
from mecanav.robot import RobotDescription
from mecanav.runtime import Node
from mecanav.se2 import wrap_angle
from schemas import (
    Diagnostics,
    Imu,
    Odometry,
    ResetOdometryRequest,
    Twist,
    TwistStamped,
    Vector3,
)
from services.fusion.config import FusionConfig, ScanOdometryConfig
from services.fusion.core import Ekf
from services.fusion.node import mount_rotations, to_measurement
from services.sim.worlds import HERE

SERVICES = ("sim", "base_driver", "imu_bridge", "lidar", "fusion")
CMD_PERIOD_NS = 50_000_000
STARTUP_TIMEOUT_S = 60.0

WORLD = f"""
map = "{HERE / "lab.yaml"}"
[start]
x = 1.0
y = 1.0
yaw = 0.0
[[boxes]]
x = 6.0
y = 4.8
length_m = 0.5
width_m = 0.5
yaw = 0.3
[[circles]]
x = 1.6
y = 4.3
radius_m = 0.15
"""


@dataclass(frozen=True)
class Waypoint:
    x_m: float
    y_m: float
    yaw_rad: float


def _table_lap() -> tuple[Waypoint, ...]:
    """One lap, anticlockwise, yaw unwrapped (a full turn per lap)."""
    west, east, south, north = 2.3, 5.7, 1.9, 4.1
    return (
        Waypoint(east, south, 0.0),
        Waypoint(east, north, math.pi / 2),
        Waypoint(west, north, math.pi),
        Waypoint(west, south, 2 * math.pi),
    )


@dataclass(frozen=True)
class LoopPlan:
    """What to drive: ``laps`` round the table at up to ``speed_m_s``."""

    laps: int = 3
    speed_m_s: float = 0.3
    turn_rad_s: float = 0.6
    start: Waypoint = Waypoint(1.0, 1.0, 0.0)
    corner: Waypoint = Waypoint(2.3, 1.9, 0.0)
    lap: tuple[Waypoint, ...] = field(default_factory=_table_lap)
    reached_m: float = 0.04
    rest_s: float = 1.0
    gain_per_s: float = 1.5
    yaw_gain_per_s: float = 2.0

    def waypoints(self) -> list[Waypoint]:
        """Start → corner → laps (yaw unwrapped across them) → start."""
        points = [self.corner]
        for k in range(self.laps):
            points += [
                Waypoint(w.x_m, w.y_m, w.yaw_rad + 2 * math.pi * k) for w in self.lap
            ]
        last = points[-1].yaw_rad
        points.append(Waypoint(self.start.x_m, self.start.y_m, last))
        return points


@dataclass
class Recording:
    """What came over Zenoh during the loop, in arrival order.

    ``inputs`` holds the wheel odometry and the phone's samples together, in
    the order they arrived, as the fusion node took them.
    """

    config: FusionConfig = field(default_factory=FusionConfig)
    truth: list[Odometry] = field(default_factory=list)
    wheel: list[Odometry] = field(default_factory=list)
    fused: list[Odometry] = field(default_factory=list)
    inputs: list[Odometry | Imu] = field(default_factory=list)
    status: list[Diagnostics] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)
    start_ns: int = 0
    end_ns: int = 0

    def listen(self, node: Node) -> None:
        for topic, stores in (
            (node.keys.sim_truth, (self.truth,)),
            (node.keys.odom_wheel, (self.wheel, self.inputs)),
            (node.keys.imu_phone, (self.inputs,)),
            (node.keys.odom, (self.fused,)),
            (node.keys.status("fusion"), (self.status,)),
        ):
            node.subscribe(topic, lambda m, stores=stores: self._add(stores, m))

    def _add(self, stores: tuple[list, ...], message: Odometry | Imu | Diagnostics):
        with self.lock:
            for store in stores:
                store.append(message)

    def latest(self, store: list[Odometry]) -> Odometry | None:
        with self.lock:
            return store[-1] if store else None


@dataclass(frozen=True)
class LoopScore:
    """The estimates scored, the slip-only return error and the path length.

    ``scan`` holds the scan matcher's last ``scan.*`` counters (empty when
    the config has no scan odometry).
    """

    fused: PathErrors
    without_lidar: PathErrors
    wheel: PathErrors
    true_heading_return_m: float
    path_m: float
    scan: dict[str, float]


@dataclass(frozen=True)
class LoopResult:
    """The loop's score, and how long it took."""

    score: LoopScore
    sim_s: float
    wall_s: float


def _path(messages: list[Odometry]) -> PlanarPath:
    messages = sorted(messages, key=lambda m: m.stamp_ns)
    poses = [m.pose.pose.to_2d() for m in messages]
    return PlanarPath(
        stamp_ns=np.array([m.stamp_ns for m in messages], dtype=float),
        x_m=np.array([p.x for p in poses]),
        y_m=np.array([p.y for p in poses]),
        yaw_rad=np.array([p.yaw for p in poses]),
    )


def replay_without_lidar(
    inputs: list[Odometry | Imu], config: FusionConfig, robot: RobotDescription
) -> PlanarPath:
    """The filter's path on ``inputs`` (in arrival order) with no scan odometry.

    The fusion node applies each sample as it arrives; so does this, through
    the same core, and keeps the estimate after each.
    """
    cfg = msgspec.structs.replace(config, scan_odometry=ScanOdometryConfig())
    ekf = Ekf(cfg)
    sensor_of = {Odometry: "odom0", Imu: "imu0"}
    mounts = mount_rotations(robot)
    stamps, poses = [], []
    for message in inputs:
        ekf.process(to_measurement(sensor_of[type(message)], message, mounts))
        state = ekf.state()
        if state.initialized:
            stamps.append(state.stamp_ns)
            poses.append((*state.position[:2], state.orientation_rpy[2]))
    stamp_ns, keep = np.unique(np.array(stamps, dtype=float), return_index=True)
    xyyaw = np.array(poses)[keep]
    return PlanarPath(
        stamp_ns=stamp_ns, x_m=xyyaw[:, 0], y_m=xyyaw[:, 1], yaw_rad=xyyaw[:, 2]
    )


def score(recording: Recording, robot: RobotDescription) -> LoopScore:
    """Each estimate's errors from the start, slip's share, the true path."""
    with recording.lock:
        truth_msgs = [m for m in recording.truth if m.stamp_ns <= recording.end_ns]
        wheel = [m for m in recording.wheel if m.stamp_ns <= recording.end_ns]
        fused = [m for m in recording.fused if m.stamp_ns <= recording.end_ns]
        inputs = [m for m in recording.inputs if m.stamp_ns <= recording.end_ns]
        scan = [s.values for s in recording.status if "scan.received" in s.values]
    without_lidar = replay_without_lidar(inputs, recording.config, robot)
    t = _path(truth_msgs)
    truth = TruthPath(stamp_ns=t.stamp_ns, x_m=t.x_m, y_m=t.y_m, yaw_rad=t.yaw_rad)
    moving = t.stamp_ns >= recording.start_ns
    steps = np.hypot(np.diff(t.x_m[moving]), np.diff(t.y_m[moving]))
    wheel = sorted(wheel, key=lambda m: m.stamp_ns)
    return LoopScore(
        fused=start_aligned_errors(_path(fused), truth, recording.start_ns),
        without_lidar=start_aligned_errors(without_lidar, truth, recording.start_ns),
        wheel=start_aligned_errors(_path(wheel), truth, recording.start_ns),
        true_heading_return_m=true_heading_return_error(
            np.array([m.stamp_ns for m in wheel], dtype=float),
            np.array([m.twist.twist.linear.x for m in wheel]),
            np.array([m.twist.twist.linear.y for m in wheel]),
            truth,
            recording.start_ns,
        ),
        path_m=float(steps.sum()),
        scan={
            k: v for k, v in (scan[-1] if scan else {}).items() if k.startswith("scan.")
        },
    )


def _wait(what: str, ready, stack: Stack, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not ready():
        stack.check()
        if time.monotonic() > deadline:
            raise TimeoutError(f"{what} within {timeout_s} s\n{stack.logs()}")
        time.sleep(0.05)


def _command(plan: LoopPlan, pose, origin: Waypoint, target: Waypoint) -> Twist:
    """Body-frame twist toward ``target``, heading blended along the leg."""
    dx, dy = target.x_m - pose.x, target.y_m - pose.y
    remaining = math.hypot(dx, dy)
    leg = math.hypot(target.x_m - origin.x_m, target.y_m - origin.y_m)
    done = 1.0 - min(1.0, remaining / leg) if leg > 0 else 1.0
    yaw_goal = origin.yaw_rad + done * (target.yaw_rad - origin.yaw_rad)
    speed = min(plan.speed_m_s, plan.gain_per_s * remaining)
    vx_w, vy_w = (
        (dx / remaining * speed, dy / remaining * speed) if remaining else (0, 0)
    )
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    wz = plan.yaw_gain_per_s * wrap_angle(yaw_goal - pose.yaw)
    wz = max(-plan.turn_rad_s, min(plan.turn_rad_s, wz))
    return Twist(
        linear=Vector3(x=c * vx_w + s * vy_w, y=-s * vx_w + c * vy_w),
        angular=Vector3(z=wz),
    )


def _hold(node: Node, seconds: float) -> None:
    pub = node.publisher(node.keys.cmd_vel)
    end = node.clock.now_ns() + round(seconds * 1e9)
    while node.clock.now_ns() < end:
        pub.put(TwistStamped())
        node.clock.sleep_until(node.clock.now_ns() + CMD_PERIOD_NS, threading.Event())


def _drive(node: Node, recording: Recording, plan: LoopPlan, progress: Progress):
    pub = node.publisher(node.keys.cmd_vel)
    stop = threading.Event()
    origin = plan.start
    points = plan.waypoints()
    for index, target in enumerate(points):
        while True:
            truth = recording.latest(recording.truth)
            pose = truth.pose.pose.to_2d()
            if math.hypot(target.x_m - pose.x, target.y_m - pose.y) < plan.reached_m:
                break
            pub.put(TwistStamped(twist=_command(plan, pose, origin, target)))
            next_ns = node.clock.now_ns() + CMD_PERIOD_NS
            if not node.clock.sleep_until(next_ns, stop):
                return
        origin = target
        if index % len(plan.lap) == 0:
            progress(
                f"lab loop: waypoint {index + 1}/{len(points)} at "
                f"{(node.clock.now_ns() - recording.start_ns) / 1e9:.0f} s sim time"
            )


def run_loop(
    run_dir: Path,
    progress: Progress,
    plan: LoopPlan | None = None,
    *,
    sim_speed: float = 4.0,
    seed: int = 0,
) -> LoopResult:
    """Start the stack in ``run_dir``, drive ``plan`` and score it."""
    plan = plan or LoopPlan()
    (run_dir / "world.toml").write_text(WORLD)
    config = run_config(
        run_dir,
        free_port(),
        world=str(run_dir / "world.toml"),
        speed=sim_speed,
        seed=seed,
    )
    loaded = load_config(config)
    parts = [Part(service) for service in SERVICES]
    with Stack(
        parts, log_dir=run_dir, config=config, sim_time=True, own_router=True
    ) as stack:
        node = stack.node
        recording = Recording(config=loaded.fusion)
        recording.listen(node)
        node.publisher(node.keys.cmd_vel)
        _wait(
            "truth, wheel odometry and fused odom flowing",
            lambda: all(
                recording.latest(s) is not None
                for s in (recording.truth, recording.wheel, recording.fused)
            ),
            stack,
            STARTUP_TIMEOUT_S,
        )
        node.call(node.keys.reset_odometry, ResetOdometryRequest(), timeout_s=5.0)
        _hold(node, plan.rest_s)
        wall0 = time.monotonic()
        recording.start_ns = node.clock.now_ns()
        _drive(node, recording, plan, progress)
        _hold(node, plan.rest_s)
        recording.end_ns = node.clock.now_ns()
        wall_s = time.monotonic() - wall0
        stack.check()
    return LoopResult(
        score=score(recording, loaded.robot),
        sim_s=(recording.end_ns - recording.start_ns) / 1e9,
        wall_s=wall_s,
    )
