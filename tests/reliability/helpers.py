"""Shared pieces of the reliability tests: a simulated stack, recorders of
its topics, services started (and killed) outside the ``Stack``, RSS.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path

import msgspec

from harness.stack import Stack
from mecanav.geometry import Transform
from mecanav.mapfile import load_map, to_message
from mecanav.runtime import Node, ServiceError
from schemas import (
    Localization,
    NavigateToPoseRequest,
    Pose,
    PoseStamped,
    Twist,
    TwistStamped,
    Vector3,
)
from services.sim.worlds import HERE
from tests.conftest import REPO, wait_until

# The lab's map with the start pose of lab.toml and nothing that is not in the map.
LAB_WORLD = f"""
map = "{HERE / "lab.yaml"}"
[start]
x = 1.0
y = 1.0
yaw = 0.0
"""


class Topics:
    """Every message of some topics, each with the receiver's clock reading."""

    def __init__(self, node: Node, **topics) -> None:
        self.lock = threading.Lock()
        self.clock = node.clock
        self.stores: dict[str, list] = {}
        for name, topic in topics.items():
            store: list = []
            self.stores[name] = store
            node.subscribe(topic, lambda m, store=store: self._add(store, m))

    def _add(self, store: list, message) -> None:
        with self.lock:
            store.append((self.clock.now_ns(), message))

    def all(self, name: str) -> list:
        with self.lock:
            return list(self.stores[name])

    def latest(self, name: str):
        with self.lock:
            store = self.stores[name]
            return store[-1][1] if store else None

    def count(self, name: str) -> int:
        with self.lock:
            return len(self.stores[name])


def wait_for(
    what: str, ready: Callable[[], object], stack: Stack, timeout_s: float = 40.0
):
    """Poll ``ready`` until it is truthy (wall-clock bound); its value. Fails
    at once if a child of the stack died, with the services' logs."""
    return wait_until(
        what, ready, timeout_s, poll_s=0.05, check=stack.check, details=stack.logs
    )


def sleep_sim(node: Node, seconds: float) -> None:
    """Let ``seconds`` of the node's (simulated) time pass."""
    assert node.clock.sleep_until(
        node.clock.now_ns() + round(seconds * 1e9), threading.Event()
    )


def service(
    stack: Stack, name: str, log_dir: Path, *extra: str, suffix: str = ""
) -> subprocess.Popen:
    """Start ``mecanav run <name>`` on the stack's network, as the Stack
    would, but owned by the test (so it can be killed and started again)."""
    argv = [
        sys.executable, "-m", "mecanav", "run", name,
        "--mode", "client", "--connect", stack.endpoint,
        "--robot", stack.robot, "--no-multicast",
    ]  # fmt: skip
    if stack.config is not None:
        argv += ["--config", str(stack.config)]
    if stack.sim_time:
        argv.append("--sim-time")
    log = open(log_dir / f"{name}{suffix}.log", "w")  # noqa: SIM115 - child owns it
    try:
        return subprocess.Popen(
            [*argv, *extra],
            cwd=REPO,
            stdout=log,
            stderr=subprocess.STDOUT,
            env={**os.environ, "PYTHONPATH": str(REPO), "PYTHONUNBUFFERED": "1"},
            start_new_session=True,
        )
    finally:
        log.close()


def end(child: subprocess.Popen) -> None:
    if child.poll() is None:
        child.kill()
    child.wait(timeout=10)


def publish_lab_map(node: Node) -> None:
    """The lab's map on the latched ``map`` key (late joiners get it too)."""
    grid = load_map(HERE / "lab.yaml")
    node.publish(node.keys.map, to_message(grid, stamp_ns=node.clock.now_ns()))


class MapToOdom(threading.Thread):
    """Plays the localizer: publishes ``map -> odom`` at 10 Hz (sim time) as
    measured once from ``sim/truth`` and fusion's ``odom`` at rest, and says
    it is converged on ``localization``."""

    def __init__(self, node: Node, transform: Transform) -> None:
        super().__init__(daemon=True)
        self.node = node
        self.transform = transform
        self.stop_event = threading.Event()

    @classmethod
    def from_rest(cls, node: Node, truth, odom) -> MapToOdom:
        t, o = truth.pose.pose.to_2d(), odom.pose.pose.to_2d()
        map_base = Transform.planar(t.x, t.y, t.yaw)
        odom_base = Transform.planar(o.x, o.y, o.yaw)
        return cls(node, map_base @ odom_base.inverse())

    def run(self) -> None:
        clock = self.node.clock
        while not self.stop_event.is_set():
            now_ns = clock.now_ns()
            self.node.publish_transform("map", "odom", self.transform, now_ns)
            self.node.publish(
                self.node.keys.localization,
                Localization(
                    stamp_ns=now_ns, frame_id="map", source="test", state="converged"
                ),
            )
            if not clock.sleep_until(clock.now_ns() + 100_000_000, self.stop_event):
                return

    def close(self) -> None:
        self.stop_event.set()
        self.join(timeout=2)


def speed(truth) -> float:
    """|v| + |wz| of one ``sim/truth`` message (m/s and rad/s, summed)."""
    t = truth.twist.twist
    return math.hypot(t.linear.x, t.linear.y) + abs(t.angular.z)


def at_rest(truth) -> bool:
    """The robot of one ``sim/truth`` message is still: under 2 cm/s and
    0.05 rad/s (3 % and 5 % of its top speeds)."""
    t = truth.twist.twist
    return math.hypot(t.linear.x, t.linear.y) < 0.02 and abs(t.angular.z) < 0.05


def rss_kib(pid: int) -> int:
    """Resident memory of ``pid`` from /proc (KiB)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise ValueError(f"/proc/{pid}/status has no VmRSS")


def pid_of(stack: Stack, name: str) -> int:
    """The pid of the stack's ``mecanav run <name>`` (or ``mecanav router``)
    child, from /proc."""
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        words = [a.decode(errors="replace") for a in argv]
        command = words[3:5] if len(words) > 4 else []
        if stack.endpoint in words and command in (["run", name], [name, "--listen"]):
            return int(entry.name)
    raise LookupError(f"no process runs {name} on {stack.endpoint}")


def wall_clock_config(path: Path) -> Path:
    """The run's config with the services on the wall clock (``sim_time``
    off), as on the robot: their timeouts then do not hang on ``clock``
    messages that travel through the same link."""
    data = msgspec.toml.decode(path.read_bytes())
    data["sim_time"] = False
    path.write_bytes(msgspec.toml.encode(data))
    return path


def without_scan_odometry(path: Path) -> Path:
    """The run's config with fusion on Appendix D alone, for stacks with no
    lidar (fusion reports a configured input that never comes as quiet)."""
    data = msgspec.toml.decode(path.read_bytes())
    data.setdefault("fusion", {}).setdefault("scan_odometry", {})["enabled"] = False
    path.write_bytes(msgspec.toml.encode(data))
    return path


class Commander(threading.Thread):
    """The laptop side: ``cmd_vel`` at 20 Hz (wall clock) while ``on`` is set."""

    def __init__(self, node: Node, vx_mps: float) -> None:
        super().__init__(daemon=True)
        self.node = node
        self.command = TwistStamped(twist=Twist(linear=Vector3(x=vx_mps)))
        self.on = threading.Event()
        self.stop_event = threading.Event()

    def run(self) -> None:
        publisher = self.node.publisher(self.node.keys.cmd_vel)
        while not self.stop_event.wait(0.05):
            if self.on.is_set():
                publisher.put(self.command)

    def close(self) -> None:
        self.stop_event.set()
        self.join(timeout=2)


def child_alive(stack: Stack, name: str) -> bool:
    try:
        pid_of(stack, name)
    except LookupError:
        return False
    return True


def navigate(node: Node, stack: Stack, goal: tuple[float, float, float]) -> str:
    """Send ``goal`` (x, y, yaw) until the planner accepts it; its goal id."""
    x, y, yaw = goal
    request = NavigateToPoseRequest(goal=PoseStamped(pose=Pose.planar(x, y, yaw)))

    def accepted():
        try:
            return node.call(node.keys.navigate, request, timeout_s=2.0)
        except ServiceError:  # NoMap, or not serving yet: try again
            return None

    return wait_for("the planner accepts the goal", accepted, stack).goal_id
