"""A console node in a thread, on loopback, and a robot-side node to feed it."""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import msgspec
import numpy as np

from mecanav.config import MecanavConfig
from mecanav.geometry import Transform
from mecanav.runtime import Node
from schemas import (
    LaserScan,
    NavStatus,
    OccupancyGrid,
    ParticleCloud,
    Path,
    Pose,
    Pose2D,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
)
from services.console.config import ConsoleConfig
from services.console.node import run
from tests.conftest import free_port, loopback, wait_until


@dataclass(frozen=True)
class Running:
    http_port: int
    zenoh_port: int
    node: Node  # the console's own

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.http_port}/"

    @property
    def ws_url(self) -> str:
        return f"ws://127.0.0.1:{self.http_port}/ws"


@contextmanager
def running_console(sim_time: bool = False, **console_fields) -> Iterator[Running]:
    """``services.console.node.run`` in a thread, listening on free ports
    (following a simulator's clock with ``sim_time``)."""
    http_port, zenoh_port = free_port(), free_port()
    config = msgspec.structs.replace(
        MecanavConfig(),
        zenoh=loopback(listen_port=zenoh_port),
        console=ConsoleConfig(port=http_port, **console_fields),
    )
    with Node("console", config.zenoh, sim_time=sim_time) as node:
        thread = threading.Thread(target=run, args=(config, node), daemon=True)
        thread.start()
        try:
            wait_for_port(http_port)
            yield Running(http_port, zenoh_port, node)
        finally:
            node.stop()
            thread.join(timeout=10)


def wait_for_port(port: int, timeout_s: float = 10.0) -> None:
    import socket

    def listening() -> bool:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                return True
        except OSError:
            return False

    wait_until(f"something to listen on 127.0.0.1:{port}", listening, timeout_s, 0.05)


def robot_node(console: Running, name: str = "robot_side") -> Node:
    return Node(name, loopback(connect_port=console.zenoh_port))


def room_map(width: int = 256, height: int = 192) -> OccupancyGrid:
    """A walled room: free inside, occupied border, unknown right third."""
    cells = np.zeros((height, width), np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = 100
    cells[:, 2 * width // 3 :] = -1
    return OccupancyGrid.from_array(
        cells, frame_id="map", resolution_m=0.05, origin=Pose2D(x=-2.0, y=-1.0)
    )


def amcl_pose(
    x: float, y: float, yaw: float, std_m: float = 0.1
) -> PoseWithCovarianceStamped:
    covariance = [0.0] * 36
    covariance[0] = covariance[7] = std_m**2
    covariance[35] = 0.01
    return PoseWithCovarianceStamped(
        stamp_ns=time.time_ns(),
        frame_id="map",
        pose=PoseWithCovariance(
            pose=Pose.planar(x, y, yaw), covariance=tuple(covariance)
        ),
    )


def ring_scan(range_m: float = 2.0, beams: int = 360) -> LaserScan:
    return LaserScan.from_arrays(
        np.full(beams, range_m, np.float32),
        stamp_ns=time.time_ns(),
        frame_id="laser",
        angle_min=0.0,
        angle_increment=2 * np.pi / beams,
        angle_max=2 * np.pi * (beams - 1) / beams,
        range_min=0.1,
        range_max=10.0,
    )


def publish_scene(node: Node, x: float = 1.0, y: float = 0.5, yaw: float = 0.3) -> None:
    """Everything the page draws, once: poses, tf, scan, particles, plan, status."""
    now = time.time_ns()
    node.publish_transform("map", "odom", Transform.identity(), now)
    node.publish_transform("odom", "base_link", Transform.planar(x, y, yaw), now)
    node.publish_transform(
        "base_link", "laser", Transform.planar(-0.1, 0.0, -np.pi / 2), now, static=True
    )
    node.publish(node.keys.amcl_pose, amcl_pose(x, y, yaw))
    node.publish(node.keys.scan, ring_scan())
    rng = np.random.default_rng(0)
    particles = np.column_stack(
        (rng.normal(x, 0.1, 300), rng.normal(y, 0.1, 300), rng.normal(yaw, 0.05, 300))
    )
    node.publish(
        node.keys.amcl_particles,
        ParticleCloud.from_array(particles, stamp_ns=now, frame_id="map"),
    )
    plan = np.column_stack((np.linspace(x, 4.0, 20), np.full(20, y), np.zeros(20)))
    node.publish(node.keys.plan, Path.from_array(plan, stamp_ns=now, frame_id="map"))
    node.publish(
        node.keys.nav_status,
        NavStatus(
            stamp_ns=now, state="following", goal_id="g1", goal=Pose.planar(4, y, 0)
        ),
    )


def drain(q: queue.Queue) -> list:
    items = []
    while True:
        try:
            items.append(q.get_nowait())
        except queue.Empty:
            return items
