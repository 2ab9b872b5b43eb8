"""Teleporting the simulated robot (a kidnap): the core method and ``sim/teleport``."""

from __future__ import annotations

import queue
import threading

import numpy as np
import pytest

from mecanav.config import MecanavConfig
from mecanav.mapfile import GridMap, MapOrigin
from mecanav.runtime import Node
from mecanav.se2 import Pose2
from schemas import Pose, PoseStamped
from services.sim.config import SimConfig, WireConfig
from services.sim.core import CommandError, Simulation, World
from services.sim.node import run
from tests.conftest import loopback


def open_world(size_m: float = 20.0, wall_x_m: float | None = None) -> World:
    """An empty square world centred on the origin, optionally a wall at x."""
    n = round(size_m / 0.05)
    cells = np.zeros((n, n), dtype=np.int8)
    origin = MapOrigin(x=-size_m / 2, y=-size_m / 2)
    if wall_x_m is not None:
        cells[:, round((wall_x_m - origin.x) / 0.05) :] = 100
    return World(GridMap(cells=cells, resolution_m=0.05, origin=origin))


def _steps(sim: Simulation, seconds: float):
    out = None
    for _ in range(round(seconds / sim.dt_s)):
        out = sim.step(np.zeros(4))
    return out


def test_teleport_moves_the_robot_and_the_wheels_see_nothing(no_slip):
    sim = Simulation(open_world(), Pose2(), no_slip)
    before = _steps(sim, 0.5)
    sim.teleport(Pose2(x=3.0, y=-2.0, yaw=1.0))
    after = _steps(sim, 0.5)
    assert (after.pose.x, after.pose.y, after.pose.yaw) == pytest.approx((3, -2, 1))
    np.testing.assert_array_equal(after.encoder_counts, before.encoder_counts)


def test_teleport_into_a_wall_is_refused_and_the_robot_stays(no_slip):
    sim = Simulation(open_world(wall_x_m=5.0), Pose2(), no_slip)
    with pytest.raises(CommandError, match="teleport to"):
        sim.teleport(Pose2(x=6.0, y=0.0, yaw=0.0))
    assert _steps(sim, 0.1).pose == Pose2()


@pytest.mark.timeout(60)
@pytest.mark.needs_firmware
def test_node_teleports_the_robot_on_sim_teleport(tmp_path, port):
    cfg = SimConfig(
        speed=2.0,
        wire=WireConfig(
            lidar_link=str(tmp_path / "lidar"),
            firmware_link=str(tmp_path / "base"),
        ),
    )
    truth: queue.Queue = queue.Queue()
    with (
        Node("sim", loopback(listen_port=port)) as sim_node,
        Node("probe", loopback(connect_port=port)) as probe,
    ):
        probe.subscribe(probe.keys.sim_truth, truth.put)
        thread = threading.Thread(
            target=run, args=(MecanavConfig(sim=cfg), sim_node), daemon=True
        )
        thread.start()
        try:
            first = truth.get(timeout=10.0).pose.pose.to_2d()
            assert (first.x, first.y) == pytest.approx((1.0, 1.0))  # the lab's start
            target = PoseStamped(frame_id="map", pose=Pose.planar(6.0, 1.5, 2.0))
            probe.publish(probe.keys.sim_teleport, target)
            deadline = 50
            while deadline:
                p = truth.get(timeout=5.0).pose.pose.to_2d()
                if p.x != pytest.approx(1.0):
                    break
                deadline -= 1
            assert (p.x, p.y, p.yaw) == pytest.approx((6.0, 1.5, 2.0), abs=1e-6)
        finally:
            sim_node.stop()
            thread.join(5.0)
    assert not thread.is_alive()
