"""AMCL in the simulator: the real stack, a driver that follows a loop, the judge.

One :class:`SimRun` starts sim (firmware in the loop) + base_driver + lidar +
imu_bridge + fusion + amcl as processes (``harness.stack.Stack``), AMCL on
the world's own map file (``[amcl] map_path``: the true map, unmapped
obstacles and all). The run's node records ``sim/truth``, ``amcl/pose``,
``status/amcl`` and tf map→odom; :meth:`SimRun.drive` follows a closed loop
of waypoints with ``cmd_vel`` (steered on the truth: the driver stands in
for a person with a joystick, not for the planner) until a condition holds
or a travel budget is spent. Errors compare each ``amcl/pose`` with the
truth interpolated at its stamp. Used by ``mecanav bench amcl`` and the
slow integration tests.
"""

from __future__ import annotations

import math
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harness.sim_config import DRIVERS, run_config
from harness.stack import Part, Stack, StackError, free_port
from mecanav.runtime import Node
from schemas import (
    Collision,
    Diagnostics,
    GlobalLocalizationRequest,
    Odometry,
    Pose,
    PoseStamped,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
    TransformStamped,
    Twist,
    TwistStamped,
    Vector3,
)
from services.sim.worlds import world_map_path

SERVICES = ("sim", *DRIVERS, "fusion", "amcl")
CMD_PERIOD_NS = 50_000_000
# Round the lab's table, clear of the walking person's path (x = 1.5 and
# y = 4.6), the chair and the box by ≥ 0.2 m beyond the 0.4 m footprint.
LAB_LOOP = ((2.2, 1.2), (6.2, 1.2), (6.2, 3.95), (2.2, 3.95))
# Round the office corridor on its outer side, the cart's lane (0.25 m off
# the offices' walls, 0.4 m wide) on the inside: the 0.4 m footprint keeps
# ≥ 0.05 m from the pillars (0.2 m deep), the printer alcove (0.25 m) and
# the cart; 31.5 m a lap, anticlockwise like the cart.
OFFICE_LOOP = ((0.5, 0.475), (10.65, 0.475), (10.65, 6.05), (0.5, 6.05))
LOOPS = {"lab": LAB_LOOP, "office_loop": OFFICE_LOOP}


@dataclass(frozen=True)
class Drive:
    """How the driver follows the loop: speed, turn gain and limits.

    It turns on the spot while facing more than ``turn_in_place_rad`` away
    from the next waypoint, and corrects its heading by at most
    ``max_steer_rad_s`` while it translates: on a loaded machine the truth
    it steers on can be a few hundred ms old, and translating while turning
    fast on a stale heading drifts the robot off the loop (it hit walls).
    """

    speed_m_s: float = 0.25
    turn_gain: float = 1.5
    max_turn_rad_s: float = 0.6
    max_steer_rad_s: float = 0.15
    turn_in_place_rad: float = 0.3
    reach_m: float = 0.15


class Track:
    """Everything recorded, as arrays (appended from Zenoh threads)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.truth: list[tuple[int, float, float, float]] = []
        self.travel_m: list[float] = []
        self.poses: list[tuple[int, float, float, float]] = []
        self.converged: dict[int, bool] = {}
        self.status: dict[int, dict[str, float]] = {}
        self.processed_ns = 0
        self.collisions: list[tuple[float, float]] = []

    def add_truth(self, msg: Odometry, jump_m: float = 0.5) -> None:
        p = msg.pose.pose.to_2d()
        with self.lock:
            step = 0.0
            if self.truth:
                _, x, y, _ = self.truth[-1]
                step = math.hypot(p.x - x, p.y - y)
                if step > jump_m:  # a teleport is not travel
                    step = 0.0
            self.travel_m.append((self.travel_m[-1] if self.travel_m else 0.0) + step)
            self.truth.append((msg.stamp_ns, p.x, p.y, p.yaw))

    def add_collision(self, msg: Collision) -> None:
        with self.lock:
            self.collisions.append((msg.pose.x, msg.pose.y))

    def add_pose(self, msg: PoseWithCovarianceStamped) -> None:
        p = msg.pose.pose.to_2d()
        with self.lock:
            self.poses.append((msg.stamp_ns, p.x, p.y, p.yaw))

    def add_status(self, msg: Diagnostics) -> None:
        with self.lock:
            self.converged[msg.stamp_ns] = msg.values.get("converged", 0.0) > 0.5
            self.status[msg.stamp_ns] = dict(msg.values)

    def add_tf(self, msg: TransformStamped, tolerance_ns: int) -> None:
        with self.lock:
            self.processed_ns = max(self.processed_ns, msg.stamp_ns - tolerance_ns)

    def latest_truth(self) -> tuple[int, float, float, float] | None:
        with self.lock:
            return self.truth[-1] if self.truth else None

    def travel_now(self) -> float:
        with self.lock:
            return self.travel_m[-1] if self.travel_m else 0.0

    def summary(self, since_ns: int = 0, last: int = 8) -> str:
        """The filter's last reports since ``since_ns`` against the truth, as text:
        what a failed trial's message carries."""
        j = self.judged(since_ns)
        until = j.stamp_ns[-1] if j.stamp_ns.size else since_ns
        with self.lock:
            poses = [p for p in self.poses if since_ns < p[0] <= until][-last:]
            status = [self.status.get(p[0], {}) for p in poses]
            truth = self.truth[-1] if self.truth else None
        lines = [
            f"{j.stamp_ns.size} poses since {since_ns * 1e-9:.1f} s, "
            f"{int(j.converged.sum())} flagged converged"
        ]
        if truth is not None:
            lines.append(
                f"truth now ({truth[1]:.2f}, {truth[2]:.2f}, {truth[3]:.2f} rad) "
                f"at {truth[0] * 1e-9:.1f} s"
            )
        errors = j.xy_m[len(j.xy_m) - len(poses) :]
        for (t, x, y, yaw), err, values in zip(poses, errors, status, strict=True):
            stats = ", ".join(f"{key} {v:.3g}" for key, v in values.items())
            lines.append(
                f"  {t * 1e-9:.1f} s: ({x:.2f}, {y:.2f}, {yaw:.2f} rad), "
                f"{err:.2f} m off; {stats}"
            )
        return "\n".join(lines)

    def judged(self, since_ns: int = 0) -> Judged:
        """AMCL's poses since ``since_ns`` against the truth at their stamps."""
        with self.lock:
            truth = np.array(self.truth, dtype=float).reshape(-1, 4)
            travel = np.array(self.travel_m)
            poses = np.array(
                [p for p in self.poses if p[0] > since_ns], dtype=float
            ).reshape(-1, 4)
            flags = np.array(
                [self.converged.get(int(p[0]), False) for p in poses], dtype=bool
            )
        t = poses[:, 0]
        x = np.interp(t, truth[:, 0], truth[:, 1])
        y = np.interp(t, truth[:, 0], truth[:, 2])
        yaw = np.interp(t, truth[:, 0], np.unwrap(truth[:, 3]))
        return Judged(
            stamp_ns=t,
            xy_m=np.hypot(poses[:, 1] - x, poses[:, 2] - y),
            yaw_rad=np.abs(np.angle(np.exp(1j * (poses[:, 3] - yaw)))),
            converged=flags,
            travel_m=np.interp(t, truth[:, 0], travel),
        )


@dataclass(frozen=True, eq=False)
class Judged:
    """Per AMCL pose: stamp, position and heading error, flag, truth's travel."""

    stamp_ns: np.ndarray
    xy_m: np.ndarray
    yaw_rad: np.ndarray
    converged: np.ndarray
    travel_m: np.ndarray


class SimRun:
    """The stack on one world; use as a context manager.

    Parameters
    ----------
    world : a built-in world's name or a world file.
    speed : simulated seconds per wall second.
    amcl : extra ``[amcl]`` settings (``map_path`` is the world's map).
    run_dir : where the config and the logs go (a temporary folder if None).
    """

    def __init__(
        self,
        world: str = "lab",
        speed: float = 3.0,
        amcl: dict | None = None,
        run_dir: Path | None = None,
        seed: int = 0,
    ) -> None:
        self._tmp = None if run_dir else tempfile.TemporaryDirectory(prefix="amcl-")
        self.run_dir = Path(run_dir or self._tmp.name)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        amcl = {"map_path": str(world_map_path(world)), **(amcl or {})}
        path = run_config(
            self.run_dir,
            free_port(),
            world=world,
            speed=speed,
            seed=seed,
            overlay={"amcl": amcl},
        )
        self.tolerance_ns = round(amcl.get("transform_tolerance_s", 1.25) * 1e9)
        self.stack = Stack(
            [Part(s) for s in SERVICES],
            log_dir=self.run_dir,
            config=path,
            sim_time=True,
            own_router=True,
        )
        self.track = Track()

    def __enter__(self) -> SimRun:
        self.stack.__enter__()
        node = self.node
        keys = node.keys
        node.subscribe(keys.sim_truth, self.track.add_truth)
        node.subscribe(keys.amcl_pose, self.track.add_pose)
        node.subscribe(keys.sim_collisions, self.track.add_collision)
        node.subscribe(keys.status("amcl"), self.track.add_status)
        node.subscribe(
            keys.tf("map", "odom"), lambda m: self.track.add_tf(m, self.tolerance_ns)
        )
        self._cmd = node.publisher(keys.cmd_vel)
        self.wait_for("the truth and AMCL's map→odom", self._streaming, 60.0)
        return self

    def __exit__(self, *exc_info) -> None:
        self.stack.__exit__(*exc_info)
        if self._tmp is not None:
            self._tmp.cleanup()

    @property
    def node(self) -> Node:
        assert self.stack.node is not None
        return self.stack.node

    def now_ns(self) -> int:
        return self.node.clock.now_ns()

    def _streaming(self) -> bool:
        return self.track.latest_truth() is not None and self.track.processed_ns > 0

    def wait_for(self, what: str, ready: Callable[[], bool], timeout_s: float) -> None:
        """Block (wall time) until ``ready()``; StackError with the logs if not."""
        deadline = time.monotonic() + timeout_s
        while not ready():
            self.stack.check()
            if time.monotonic() > deadline:
                raise StackError(
                    f"no {what} within {timeout_s:.0f} s\n{self.stack.logs()}"
                )
            time.sleep(0.05)

    def report(self, since_ns: int = 0) -> str:
        """A failure's evidence: the filter's last reports against the truth
        (:meth:`Track.summary`), the stack's hiccups and its logs' tails."""
        hiccups = ", ".join(f"{k} {v}" for k, v in self.hiccups().items())
        return (
            f"{self.track.summary(since_ns)}\nstack hiccups: {hiccups}\n"
            f"{self.stack.logs()}"
        )

    def hiccups(self) -> dict[str, int]:
        """How often the stack itself stumbled (an overloaded machine): the sim
        behind its speed, base_driver reconnecting, AMCL dropping scans that
        waited in vain for their odometry (one line per run of drops)."""
        found = {}
        for service, needle in (
            ("sim", "cannot keep up"),
            ("base_driver", "will reconnect"),
            ("amcl", "dropped scans"),
        ):
            path = self.run_dir / f"{service}.log"
            text = path.read_text(errors="replace") if path.exists() else ""
            found[service] = text.count(needle)
        return found

    # -- commands -----------------------------------------------------------

    def initial_pose(
        self, x: float, y: float, yaw: float, std_m: float, std_rad: float
    ) -> None:
        """Publish ``initialpose`` (map frame) with these standard deviations."""
        cov = np.zeros((6, 6))
        cov[0, 0] = cov[1, 1] = std_m**2
        cov[5, 5] = std_rad**2
        self.node.publish(
            self.node.keys.initialpose,
            PoseWithCovarianceStamped(
                stamp_ns=self.now_ns(),
                frame_id="map",
                pose=PoseWithCovariance(
                    pose=Pose.planar(x, y, yaw), covariance=tuple(cov.ravel())
                ),
            ),
        )

    def global_localization(self) -> int:
        """Restart AMCL's global search; the number of particles it spread."""
        reply = self.node.call(
            self.node.keys.global_localization,
            GlobalLocalizationRequest(),
            timeout_s=10.0,
        )
        return reply.particles

    def teleport(self, x: float, y: float, yaw: float) -> None:
        """Move the robot in the sim and wait until the truth shows it there."""
        self.node.publish(
            self.node.keys.sim_teleport,
            PoseStamped(frame_id="map", pose=Pose.planar(x, y, yaw)),
        )

        def there() -> bool:
            t = self.track.latest_truth()
            return t is not None and math.hypot(t[1] - x, t[2] - y) < 0.05

        self.wait_for("teleported truth", there, 10.0)

    def settle(self, seconds: float) -> None:
        """Stand still for ``seconds`` of simulated time."""
        end = self.now_ns() + round(seconds * 1e9)
        while self.now_ns() < end:
            self._cmd.put(TwistStamped())
            self._sleep()

    def catch_up(self, stamp_ns: int, timeout_s: float = 60.0) -> None:
        """Wait (standing still) until AMCL has handled the scans up to ``stamp_ns``."""
        deadline = time.monotonic() + timeout_s
        while self.track.processed_ns < stamp_ns:
            self.stack.check()
            if time.monotonic() > deadline:
                raise StackError(
                    f"AMCL did not catch up within {timeout_s:.0f} s\n"
                    f"{self.stack.logs()}"
                )
            self._cmd.put(TwistStamped())
            self._sleep()

    def _sleep(self, stall_s: float = 20.0) -> None:
        """One command period of simulated time; StackError if the sim stalls."""
        clock = self.node.clock
        until = clock.now_ns() + CMD_PERIOD_NS
        deadline = time.monotonic() + stall_s
        while clock.now_ns() < until:
            self.stack.check()
            if time.monotonic() > deadline:
                raise StackError(
                    f"simulated time stood still for {stall_s:.0f} s\n"
                    f"{self.stack.logs()}"
                )
            time.sleep(0.005)

    def drive(
        self,
        loop: tuple[tuple[float, float], ...],
        target: int,
        budget_m: float,
        until: Callable[[], bool] = lambda: False,
        drive: Drive = Drive(),
    ) -> int:
        """Follow ``loop`` from waypoint ``target`` for ``budget_m`` of travel
        or until ``until()`` (or twice the budget's driving time, when held
        by an obstacle); returns the next waypoint, then stops.

        Steers on ``sim/truth``: towards the target waypoint at
        ``speed_m_s`` in the map frame (the wheels are mecanum), facing the
        direction of travel (see :class:`Drive`).
        """
        start_m = self.track.travel_now()
        # A robot held by an obstacle travels no more: give up after twice
        # the budget's driving time.
        end_ns = self.now_ns() + round((2 * budget_m / drive.speed_m_s + 5) * 1e9)
        points = np.asarray(loop, dtype=float)
        while (
            self.track.travel_now() - start_m < budget_m
            and self.now_ns() < end_ns
            and not until()
        ):
            truth = self.track.latest_truth()
            assert truth is not None
            _, x, y, yaw = truth
            dx, dy = points[target] - (x, y)
            if math.hypot(dx, dy) < drive.reach_m:
                target = (target + 1) % len(points)
                continue
            d = math.hypot(dx, dy)
            vx_w, vy_w = drive.speed_m_s * dx / d, drive.speed_m_s * dy / d
            c, s = math.cos(yaw), math.sin(yaw)
            turn = math.remainder(math.atan2(dy, dx) - yaw, 2 * math.pi)
            if abs(turn) > drive.turn_in_place_rad:
                vx_w = vy_w = 0.0
                limit = drive.max_turn_rad_s
            else:
                limit = drive.max_steer_rad_s
            wz = max(-limit, min(limit, drive.turn_gain * turn))
            self._cmd.put(
                TwistStamped(
                    stamp_ns=self.now_ns(),
                    frame_id="base_link",
                    twist=Twist(
                        linear=Vector3(x=c * vx_w + s * vy_w, y=-s * vx_w + c * vy_w),
                        angular=Vector3(z=wz),
                    ),
                )
            )
            self._sleep()
        self._cmd.put(TwistStamped())
        return target
