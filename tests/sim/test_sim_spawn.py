"""Obstacles spawned at run time (``sim/spawn``) stop beams and the robot."""

from __future__ import annotations

import numpy as np
import pytest

from mecanav.mapfile import GridMap, MapOrigin
from mecanav.se2 import Pose2
from schemas import SpawnObstacle
from services.sim.core import Box, Circle, World, WorldError, footprint_samples
from services.sim.node import obstacle

RES = 0.05


def empty_world() -> World:
    """A 10 m × 10 m empty map with its corner at (0, 0)."""
    return World(
        GridMap(
            cells=np.zeros((200, 200), np.int8), resolution_m=RES, origin=MapOrigin()
        )
    )


def test_a_spawned_box_stops_a_beam_that_went_through_before():
    world = empty_world()
    beam = (np.array([1.0]), np.array([5.0]), np.array([0.0]), np.array([0.0]), 8.0)
    assert not world.cast(*beam).range_m[0] < 8.0
    world.add(Box(x=4.0, y=5.0, length_m=0.4, width_m=0.4))
    # The box's near face is at 4.0 - 0.2 m, the beam starts at 1.0 m.
    assert world.cast(*beam).range_m[0] == pytest.approx(2.8, abs=1e-6)


def test_a_spawned_circle_is_a_contact_and_shows_in_the_true_occupancy():
    world = empty_world()
    samples = footprint_samples(0.3, 0.2, RES / 2)
    at = Pose2(x=2.0, y=2.0, yaw=0.0)
    assert world.footprint_contact(at, 0.3, 0.2, 0.0, samples) is None
    world.add(Circle(x=2.2, y=2.0, radius_m=0.1))
    contact = world.footprint_contact(at, 0.3, 0.2, 0.0, samples)
    assert contact is not None and contact.kind == "circle"
    assert world.occupancy_at(0.0)[40, 44] == 100  # the cell centred at (2.225, 2.025)


def test_spawn_messages_become_obstacles_and_bad_sizes_are_refused():
    box = obstacle(SpawnObstacle(shape="box", x=1, y=2, length_m=0.5, width_m=0.3))
    assert box == Box(x=1, y=2, length_m=0.5, width_m=0.3)
    assert obstacle(SpawnObstacle(shape="circle", radius_m=0.2)) == Circle(
        x=0, y=0, radius_m=0.2
    )
    with pytest.raises(WorldError, match="shape 'circle'"):
        obstacle(SpawnObstacle(shape="circle"))
    with pytest.raises(WorldError, match="shape 'cone'"):
        obstacle(SpawnObstacle(shape="cone", radius_m=1.0))
    # A box over the whole world, or one 1e12 m away, is no obstacle either.
    with pytest.raises(WorldError, match=r"length_m, width_m <= 100"):
        obstacle(SpawnObstacle(shape="box", length_m=1e12, width_m=1.0))
    with pytest.raises(WorldError, match=r"centre within ±10000 m"):
        obstacle(SpawnObstacle(shape="circle", x=1e12, radius_m=0.2))
