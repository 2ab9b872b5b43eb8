"""Projecting a scan into the map frame, and thinning arrays for display."""

from __future__ import annotations

import math

import numpy as np
import pytest

from schemas import Pose2D
from services.console.core import evenly, project_scan


def test_a_beam_straight_ahead_lands_ahead_of_the_laser():
    points = project_scan(
        np.array([2.0]), np.array([0.0]), 0.1, 10.0, Pose2D(x=1.0, y=2.0), 100
    )
    np.testing.assert_allclose(points, [[3.0, 2.0]])


def test_the_laser_heading_rotates_every_beam():
    # Laser at (1, 0) facing +y; a beam at +90° in the laser points along -x.
    laser = Pose2D(x=1.0, y=0.0, yaw=math.pi / 2)
    points = project_scan(
        np.array([1.0, 1.0]), np.array([0.0, math.pi / 2]), 0.0, 0.0, laser, 100
    )
    np.testing.assert_allclose(points, [[1.0, 1.0], [0.0, 0.0]], atol=1e-12)


def test_beams_without_a_return_or_out_of_range_are_left_out():
    ranges = np.array([np.inf, np.nan, 0.05, 1.0, 12.0], np.float32)
    angles = np.zeros(5)
    points = project_scan(ranges, angles, 0.1, 10.0, Pose2D(), 100)
    np.testing.assert_allclose(points, [[1.0, 0.0]])


def test_a_long_scan_is_thinned_to_at_most_max_points():
    ranges = np.ones(2000)
    angles = np.linspace(0, 2 * np.pi, 2000, endpoint=False)
    points = project_scan(ranges, angles, 0.0, 0.0, Pose2D(), 720)
    assert len(points) == 667  # every 3rd of 2000
    np.testing.assert_allclose(np.hypot(points[:, 0], points[:, 1]), 1.0)


def test_ranges_and_angles_of_different_lengths_are_refused():
    with pytest.raises(ValueError, match="one angle per range"):
        project_scan(np.ones(3), np.ones(2), 0.0, 0.0, Pose2D(), 10)


def test_evenly_keeps_the_first_and_last_rows_in_order():
    rows = np.arange(100.0).reshape(50, 2)
    kept = evenly(rows, 5)
    assert kept[:, 0].tolist() == [0.0, 24.0, 48.0, 74.0, 98.0]


def test_evenly_returns_a_short_array_as_a_copy():
    rows = np.arange(6.0).reshape(3, 2)
    kept = evenly(rows, 10)
    kept[0, 0] = 99.0
    assert rows[0, 0] == 0.0
