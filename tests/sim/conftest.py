"""Shared builders for the simulator tests: open worlds and slip-free configs."""

from __future__ import annotations

import numpy as np
import pytest

from mecanav.mapfile import GridMap, MapOrigin
from services.sim.config import SimConfig, SlipConfig
from services.sim.core import World


def open_world(size_m: float = 20.0, wall_x_m: float | None = None, **obstacles):
    """An empty square world centred on the origin, optionally a wall at x."""
    n = round(size_m / 0.05)
    cells = np.zeros((n, n), dtype=np.int8)
    origin = MapOrigin(x=-size_m / 2, y=-size_m / 2)
    if wall_x_m is not None:
        col = round((wall_x_m - origin.x) / 0.05)
        cells[:, col:] = 100
    return World(GridMap(cells=cells, resolution_m=0.05, origin=origin), **obstacles)


@pytest.fixture
def no_slip() -> SimConfig:
    return SimConfig(slip=SlipConfig(mean=0.0, std=0.0))
