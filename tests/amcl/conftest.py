"""Shared fixtures for the AMCL tests: the synthetic lab and the seed robot's laser."""

from __future__ import annotations

import numpy as np
import pytest

from harness.amcl import scenario as sc
from mecanav.robot import RobotDescription
from mecanav.se2 import Pose2
from services.amcl.core import LocalizationMap


@pytest.fixture(scope="session")
def lab() -> LocalizationMap:
    return sc.lab_map().grid()


@pytest.fixture(scope="session")
def mount() -> Pose2:
    m = RobotDescription().laser
    return Pose2(x=m.x, y=m.y, yaw=m.yaw)


def _box_grid(rows: int = 40, cols: int = 60) -> np.ndarray:
    occ = np.zeros((rows, cols), np.int8)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 100
    return occ


@pytest.fixture
def box_grid():
    """Makes a closed room: occupied border one cell thick, free inside."""
    return _box_grid
