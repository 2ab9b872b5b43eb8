"""``mecanav bench console``: the console's own CPU while it shows a live robot.

The console runs as a child process (``mecanav run console``); this process
plays the robot on loopback — a 2048 × 2048 map published whole every 5 s
with a changing 128 × 128 region every 0.5 s in between, scans (720 beams) at
10 Hz, odometry and tf at 20 Hz, 500 particles at 5 Hz — and holds one
WebSocket client that reads everything. The child's CPU time comes from
``/proc/<pid>/stat``; the figure is the median over five 2 s windows.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from websockets.sync.client import connect

from mecanav.benchmark import Metric, Progress
from mecanav.geometry import Transform
from mecanav.runtime import Node, ZenohSettings
from schemas import (
    LaserScan,
    OccupancyGrid,
    OccupancyGridUpdate,
    Odometry,
    ParticleCloud,
    Pose,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
)

REPO = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Scenario:
    """What the bench's robot publishes and how long the CPU is watched."""

    map_side: int = 2048
    region_side: int = 128
    beams: int = 720
    particles: int = 500
    windows: int = 5
    window_s: float = 2.0
    warmup_s: float = 3.0


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` (and its threads)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class _Robot:
    """Publishes the bench's robot until stopped."""

    def __init__(self, node: Node, scenario: Scenario) -> None:
        self.node = node
        self.scenario = scenario
        self.rng = np.random.default_rng(0)
        side = scenario.map_side
        self.cells = np.full((side, side), -1, np.int8)
        self.cells[
            side // 2 - 125 : side // 2 + 125, side // 2 - 125 : side // 2 + 125
        ] = 0
        self.stop = threading.Event()

    def run(self) -> None:
        keys, node = self.node.keys, self.node
        beams, n = self.scenario.beams, self.scenario.particles
        angles = np.linspace(-np.pi, np.pi, beams, endpoint=False)
        start = time.monotonic()
        tick = 0
        while not self.stop.is_set():
            now_ns = time.time_ns()
            t = time.monotonic() - start
            x, y, yaw = 1.0 + 0.2 * np.sin(t), 0.5, 0.1 * t
            pose = Pose.planar(x, y, yaw)
            node.publish(
                keys.odom,
                Odometry(
                    stamp_ns=now_ns, frame_id="odom", pose=PoseWithCovariance(pose=pose)
                ),
            )
            node.publish_transform(
                "odom", "base_link", Transform.planar(x, y, yaw), now_ns
            )
            if tick % 2 == 0:
                ranges = (
                    3.0 + 0.5 * np.sin(4 * angles + t) + self.rng.normal(0, 0.01, beams)
                )
                node.publish(
                    keys.scan,
                    LaserScan.from_arrays(
                        ranges.astype(np.float32),
                        stamp_ns=now_ns,
                        frame_id="laser",
                        angle_min=-np.pi,
                        angle_increment=2 * np.pi / beams,
                        range_min=0.1,
                        range_max=12.0,
                    ),
                )
            if tick % 4 == 0:
                particles = np.column_stack(
                    (
                        self.rng.normal(x, 0.1, n),
                        self.rng.normal(y, 0.1, n),
                        self.rng.normal(yaw, 0.05, n),
                    )
                )
                node.publish(
                    keys.amcl_particles,
                    ParticleCloud.from_array(
                        particles, stamp_ns=now_ns, frame_id="map"
                    ),
                )
                node.publish(
                    keys.amcl_pose,
                    PoseWithCovarianceStamped(
                        stamp_ns=now_ns,
                        frame_id="map",
                        pose=PoseWithCovariance(pose=pose, covariance=(0.01,) * 36),
                    ),
                )
            if tick % 10 == 0:
                self._change_map(keys, tick)
            tick += 1
            self.stop.wait(0.05)

    def _change_map(self, keys, tick: int) -> None:
        """A new square region of walls and free space, as SLAM grows the map."""
        side = self.scenario.region_side
        r0, c0 = self.rng.integers(0, self.scenario.map_side - side, 2)
        region = np.where(self.rng.random((side, side)) < 0.1, 100, 0).astype(np.int8)
        self.cells[r0 : r0 + side, c0 : c0 + side] = region
        if tick % 100 == 0:
            self.node.publish(
                keys.map, OccupancyGrid.from_array(self.cells, frame_id="map")
            )
        else:
            self.node.publish(
                keys.map_updates,
                OccupancyGridUpdate(
                    stamp_ns=time.time_ns(),
                    frame_id="map",
                    x=int(c0),
                    y=int(r0),
                    width=side,
                    height=side,
                    cells=region.tobytes(),
                ),
            )


def _client(url: str, stop: threading.Event, counts: dict[str, int]) -> None:
    deadline = time.monotonic() + 15
    while not stop.is_set():
        try:
            with connect(url) as ws:
                while not stop.is_set():
                    try:
                        message = ws.recv(timeout=0.5)
                    except TimeoutError:
                        continue
                    kind = "live" if isinstance(message, str) else "grid"
                    counts[kind] = counts.get(kind, 0) + 1
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def run(progress: Progress, scenario: Scenario | None = None) -> dict[str, Metric]:
    sc = scenario or Scenario()
    zenoh_port, http_port = _free_port(), _free_port()
    with tempfile.TemporaryDirectory() as tmp:
        config = Path(tmp) / "robot.toml"
        config.write_text(f"[console]\nport = {http_port}\n")
        child = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "mecanav",
                "run",
                "console",
                "--config",
                str(config),
                "--no-multicast",
                "--listen",
                f"tcp/127.0.0.1:{zenoh_port}",
            ],
            cwd=REPO,
            env={**os.environ, "PYTHONPATH": str(REPO)},
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        settings = ZenohSettings(
            connect=[f"tcp/127.0.0.1:{zenoh_port}"], multicast_scouting=False
        )
        stop = threading.Event()
        counts: dict[str, int] = {}
        try:
            with Node("bench_robot", settings) as node:
                robot = _Robot(node, sc)
                threading.Thread(target=robot.run, daemon=True).start()
                client = threading.Thread(
                    target=_client,
                    args=(f"ws://127.0.0.1:{http_port}/ws", stop, counts),
                    daemon=True,
                )
                client.start()
                progress(f"console pid {child.pid}: warming up {sc.warmup_s:.0f} s")
                time.sleep(sc.warmup_s)
                samples = []
                live_before = counts.get("live", 0)
                measured_s = 0.0
                for i in range(sc.windows):
                    cpu0, wall0 = _cpu_s(child.pid), time.monotonic()
                    time.sleep(sc.window_s)
                    cpu1, wall1 = _cpu_s(child.pid), time.monotonic()
                    measured_s += wall1 - wall0
                    samples.append(100.0 * (cpu1 - cpu0) / (wall1 - wall0))
                    progress(
                        f"window {i + 1}/{sc.windows}: {samples[-1]:.1f} % of a core"
                    )
                live_hz = (counts.get("live", 0) - live_before) / measured_s
                progress(f"the client got {counts} frames (live, grid)")
                robot.stop.set()
                stop.set()
                client.join(timeout=5)
        finally:
            child.terminate()
            try:
                child.wait(timeout=10)
            except subprocess.TimeoutExpired:
                child.kill()
    return {
        "cpu_percent": Metric(
            value=round(statistics.median(samples), 2),
            unit="% of a core",
            target=15.0,
            better="lower",
        ),
        "live_frame_hz": Metric(value=round(live_hz, 2), unit="Hz"),
    }
