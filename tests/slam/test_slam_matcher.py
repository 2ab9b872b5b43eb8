"""Front-end matching on a synthetic room: known offsets recovered below a cell.

Hector's matcher (Kohlbrecher et al. 2011) reaches sub-cell accuracy by
Gauss-Newton on the bilinearly interpolated grid; the issue asks < 1 cm and
< 0.2° for a scan matched against its own room's map.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from slam_synthetic import cast, room

from mecanav.se2 import transform_points
from services.slam.core.grid import GridUpdate, ProbabilityGrid
from services.slam.core.matcher import correlative, refine
from services.slam.core.search import branch_and_bound, precompute

ANGLES = np.linspace(-math.pi, math.pi, 360, endpoint=False)  # Delta-2A-like fan
UPDATE = GridUpdate.from_probabilities(0.4, 0.7, 0.12, 0.97)


def _scan(pose: np.ndarray) -> np.ndarray:
    r = cast(room(), pose, ANGLES, 8.0)
    ok = np.isfinite(r)
    return np.column_stack([r[ok] * np.cos(ANGLES[ok]), r[ok] * np.sin(ANGLES[ok])])


def _room_map(rng: np.random.Generator, views: int = 30) -> ProbabilityGrid:
    # The room's walls sit on multiples of 5 cm; an origin of -5.025 m puts them
    # mid-cell. (On a cell boundary the map itself is off by up to half a cell.)
    grid = ProbabilityGrid((200, 200), 0.05, -5.025, -5.025, UPDATE)
    for _ in range(views):
        pose = np.array(
            [rng.uniform(-2, 2), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)]
        )
        grid.insert(pose[:2], transform_points(pose, _scan(pose)))
    return grid


def test_insert_marks_the_hit_occupied_and_the_ray_free():
    grid = ProbabilityGrid((20, 20), 0.05, 0.0, 0.0, UPDATE)
    grid.insert(np.array([0.51, 0.21]), np.array([[0.51, 0.51]]))
    assert np.argwhere(grid.prob > 0.5).tolist() == [[10, 10]]
    assert grid.prob[4:10, 10].max() < 0.5  # cells between sensor and hit
    assert grid.prob[10, 10] == pytest.approx(0.7)
    assert (grid.prob[11:, :] == UPDATE.unknown_prob).all()  # behind the hit


def test_correlative_then_gauss_newton_recover_a_known_offset_below_1cm_and_02deg():
    rng = np.random.default_rng(0)
    grid = _room_map(rng)
    for _ in range(5):
        true = np.array(
            [rng.uniform(-2, 2), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)]
        )
        start = true + np.array([0.08, -0.07, math.radians(3.0)])
        points = _scan(true)
        coarse = correlative(
            grid, points, start, 0.15, math.radians(5), math.radians(0.5)
        )
        fine = refine(grid, points, coarse.pose, 20, 0.0, 0.0)
        assert math.hypot(*(fine.pose[:2] - true[:2])) < 0.01
        assert abs(math.degrees(fine.pose[2] - true[2])) < 0.2
        assert fine.score > 0.8


def test_gauss_newton_alone_converges_from_a_one_cell_error():
    rng = np.random.default_rng(1)
    grid = _room_map(rng)
    true = np.array([0.4, -0.3, 0.7])
    start = true + np.array([-0.04, 0.03, math.radians(1.0)])
    fine = refine(grid, _scan(true), start, 20, 0.0, 0.0)
    assert math.hypot(*(fine.pose[:2] - true[:2])) < 0.01


def test_branch_and_bound_finds_a_pose_a_metre_and_15_degrees_away():
    rng = np.random.default_rng(2)
    grid = _room_map(rng)
    true = np.array([-1.0, 0.5, -0.4])
    guess = true + np.array([0.8, -0.6, math.radians(15.0)])
    pre = precompute(grid, 5, 30)
    found = branch_and_bound(
        pre, _scan(true), guess, 1.2, math.radians(20), math.radians(0.5), 0.6
    )
    assert found is not None
    assert math.hypot(*(found.pose[:2] - true[:2])) < 0.06
    assert abs(math.degrees(found.pose[2] - true[2])) < 0.6


def test_branch_and_bound_returns_none_when_nothing_beats_the_threshold():
    rng = np.random.default_rng(3)
    grid = _room_map(rng, views=5)
    # A scan of a different place (a lone wall) cannot score 0.9 in the room.
    wall = np.column_stack([np.full(50, 2.0), np.linspace(-6, 6, 50)])
    pre = precompute(grid, 4, 10)
    found = branch_and_bound(
        pre, wall, np.zeros(3), 0.5, math.radians(10), math.radians(1.0), 0.9
    )
    assert found is None


def test_correlative_search_read_in_pieces_finds_the_same_pose_and_score():
    """A wide window is searched a few angles at a time to bound memory; the
    pieces must not change the answer (same pose, same score, bit for bit)."""
    rng = np.random.default_rng(3)
    grid = _room_map(rng)
    truth = np.array([0.4, -0.3, 0.25])
    pts = _scan(truth)
    start = truth + [0.22, -0.17, -0.3]
    whole = correlative(
        grid, pts, start, 0.3, 0.4, math.radians(0.5), 2.0, 2.0, max_lookups=10**9
    )
    pieces = correlative(
        grid, pts, start, 0.3, 0.4, math.radians(0.5), 2.0, 2.0, max_lookups=5000
    )
    np.testing.assert_array_equal(pieces.pose, whole.pose)
    assert pieces.score == whole.score
    assert np.hypot(*(whole.pose[:2] - truth[:2])) < 0.05
