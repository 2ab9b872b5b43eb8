"""The SLAM service on the simulated robot: it maps the lab, tracks the truth,
publishes map→odom and saves a map that map_server (and AMCL) can load.
"""

from __future__ import annotations

import math
import queue
import threading

import numpy as np
import pytest

from harness.sim_config import DRIVERS, run_config
from harness.stack import Part, Stack
from mecanav.mapfile import load_map
from schemas import SaveMapRequest, Twist, TwistStamped, Vector3
from services.sim.worlds import load_world
from tests.conftest import free_port

pytestmark = [
    pytest.mark.slow,
    pytest.mark.timeout(180),
    pytest.mark.needs_firmware,
]

# (vx, vy, wz, seconds of sim time): along the lab, strafe, turn, come back.
SCRIPT = ((0.3, 0.0, 0.0, 6.0), (0.0, 0.25, 0.0, 4.0), (0.0, 0.0, 0.6, 4.0))


def drive(node, vx: float, vy: float, wz: float, seconds: float) -> None:
    cmd = TwistStamped(twist=Twist(linear=Vector3(x=vx, y=vy), angular=Vector3(z=wz)))
    now = node.clock.now_ns()
    end = now + round(seconds * 1e9)
    while now < end:
        node.publish(node.keys.cmd_vel, cmd)
        assert node.clock.sleep_until(now + 50_000_000, threading.Event())
        now = node.clock.now_ns()


def test_slam_maps_the_lab_and_saves_a_loadable_map(tmp_path):
    config = run_config(tmp_path, free_port(), world="lab", speed=2.0)
    parts = [Part(s) for s in ("sim", *DRIVERS, "fusion", "slam")]
    with Stack(
        parts, log_dir=tmp_path, config=config, sim_time=True, own_router=True
    ) as stack:
        node = stack.node
        poses: queue.Queue = queue.Queue()
        truths: list = []
        maps: queue.Queue = queue.Queue()
        node.subscribe(node.keys.slam_pose, poses.put)
        node.subscribe(node.keys.sim_truth, truths.append)
        node.subscribe(node.keys.map, maps.put)
        try:
            first = poses.get(timeout=60)  # SLAM's map frame: the pose of this scan
        except queue.Empty:
            pytest.fail(f"no slam/pose\n{stack.logs()}")
        start = min(truths, key=lambda t: abs(t.stamp_ns - first.stamp_ns))
        start = start.pose.pose.to_2d()
        for leg in SCRIPT:
            drive(node, *leg)
        drive(node, 0.0, 0.0, 0.0, 3.0)
        stack.check()
        last = None
        while not poses.empty():
            last = poses.get()
        # SLAM may lag on a busy machine: compare at the pose's own stamp.
        truth = min(truths, key=lambda t: abs(t.stamp_ns - last.stamp_ns))
        assert abs(truth.stamp_ns - last.stamp_ns) < 50_000_000
        truth = truth.pose.pose.to_2d()
        response = node.call(
            node.keys.save_map, SaveMapRequest(path="lab"), timeout_s=20
        )
        latest_map = None
        while not maps.empty():
            latest_map = maps.get()
    # SLAM's map frame starts at the robot's start pose: compare relative motion.
    c, s = math.cos(start.yaw), math.sin(start.yaw)
    dx, dy = truth.x - start.x, truth.y - start.y
    expected = (c * dx + s * dy, -s * dx + c * dy)
    got = last.pose.pose.to_2d()
    assert math.hypot(got.x - expected[0], got.y - expected[1]) < 0.10
    assert abs(math.remainder(got.yaw - (truth.yaw - start.yaw), math.tau)) < 0.05
    assert latest_map is not None and latest_map.width < 400  # cropped to the lab
    assert response.yaml_path == str(tmp_path / "lab.yaml")
    saved = load_map(response.yaml_path)
    assert saved.cells.shape == (latest_map.height, latest_map.width)
    occupied = (saved.cells == 100).sum()
    free = (saved.cells == 0).sum()
    assert free * saved.resolution_m**2 > 8.0  # m² of the lab seen free
    assert occupied > 100  # walls and tables
    # Walls where the world has walls: the saved map's occupied cells, put in the
    # world frame through the start pose, sit on or beside the true map's.
    world = load_world("lab")
    true_occupied = world.grid.cells >= 50
    rows, cols = np.nonzero(saved.cells == 100)
    x = saved.origin.x + (cols + 0.5) * saved.resolution_m
    y = saved.origin.y + (rows + 0.5) * saved.resolution_m
    wx = start.x + c * x - s * y
    wy = start.y + s * x + c * y
    res = world.grid.resolution_m
    tr = np.clip(
        ((wy - world.grid.origin.y) / res).astype(int), 1, true_occupied.shape[0] - 2
    )
    tc = np.clip(
        ((wx - world.grid.origin.x) / res).astype(int), 1, true_occupied.shape[1] - 2
    )
    near = np.zeros_like(tr, dtype=bool)
    for dr in (-2, -1, 0, 1, 2):
        for dc in (-2, -1, 0, 1, 2):
            near |= true_occupied[tr + dr, tc + dc]
    assert near.mean() > 0.8
