"""The sim's Delta-2A bytes through the lidar service's own decoder and assembler.

Both sides read the device's angles as clockwise (``[sim.lidar] clockwise``
and ``[lidar] clockwise``, both true by default) and both place the laser
from the robot description's mount (yaw −90°: the laser's x axis points to
the robot's right, so straight ahead is laser angle +90°). A scan decoded by
the lidar service must then show the world where the sim put it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanav.robot import RobotDescription
from mecanav.se2 import Pose2
from services.lidar.build import assembler, model_of
from services.lidar.config import LidarConfig
from services.sim.config import SimConfig, SlipConfig
from services.sim.config import SimLidarConfig as SimLidarConfig
from services.sim.core import Box, Simulation
from tests.sim.conftest import open_world

QUIET = SimLidarConfig(
    range_noise_m=0.0, range_noise_per_m=0.0, dropout_probability=0.0
)


def _one_scan(sim: Simulation, cfg: LidarConfig):
    """Step the robot at rest, decode every frame, return the first whole turn."""
    model = model_of(cfg)
    decoder = model.make_decoder(0.0)
    scans = assembler(cfg)
    for _ in range(200):
        out = sim.step(np.zeros(4))
        for frame in out.lidar_frames:
            for block in model.to_blocks(decoder.feed(frame.data, out.stamp_ns)):
                done = scans.push(block)
                if done:
                    return done[0]
    raise AssertionError("no complete scan in 2 s of simulated time")


def _bin(scan, angle_rad: float) -> float:
    k = round((angle_rad % (2 * math.pi)) / scan.angle_increment_rad)
    return float(scan.ranges_m[k % scan.ranges_m.shape[0]])


def test_a_wall_ahead_appears_at_laser_angle_plus_90_degrees():
    """Wall at world x = 2 m, robot at the origin facing +x, laser 0.1 m behind
    the centre: ahead (laser +90°) reads 2.1 m; the laser's own +x (robot's
    right) and −x (robot's left) see nothing within 8 m of the open world."""
    robot = RobotDescription()
    sim = Simulation(
        open_world(size_m=40.0, wall_x_m=2.0),
        Pose2(),
        SimConfig(lidar=QUIET, slip=SlipConfig(mean=0.0, std=0.0)),
        robot=robot,
    )
    scan = _one_scan(sim, LidarConfig())
    assert robot.laser.yaw == pytest.approx(-math.pi / 2)
    assert _bin(scan, math.pi / 2) == pytest.approx(2.1, abs=0.002)
    assert math.isinf(_bin(scan, 0.0)) and math.isinf(_bin(scan, math.pi))
    # 30° to the left of ahead (laser 120°): the wall at 2.1 / cos 30°.
    assert _bin(scan, math.radians(120)) == pytest.approx(2.1 / math.cos(0.5236), 0.01)


def test_a_box_to_the_robots_left_appears_at_laser_angle_180_degrees():
    """A box 1.5 m to the robot's left (world +y): the laser's −x axis."""
    world = open_world(
        size_m=40.0, boxes=[Box(x=0.0, y=1.5, length_m=2.0, width_m=1.0)]
    )
    sim = Simulation(world, Pose2(), SimConfig(lidar=QUIET))
    scan = _one_scan(sim, LidarConfig())
    # Box face at y = 1.0; the laser sits at (−0.1, 0): 1.0 m straight left.
    assert _bin(scan, math.pi) == pytest.approx(1.0, abs=0.002)
    assert math.isinf(_bin(scan, 0.0))


def test_counter_clockwise_decoding_of_clockwise_bytes_mirrors_the_scan():
    """The convention matters: decoded as counter-clockwise, the wall ahead
    moves to laser −90° (the robot's back), where the sim saw nothing."""
    sim = Simulation(
        open_world(size_m=40.0, wall_x_m=2.0), Pose2(), SimConfig(lidar=QUIET)
    )
    scan = _one_scan(sim, LidarConfig(clockwise=False))
    assert _bin(scan, -math.pi / 2) == pytest.approx(2.1, abs=0.002)
    assert math.isinf(_bin(scan, math.pi / 2))
