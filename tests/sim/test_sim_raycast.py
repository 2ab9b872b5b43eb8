"""Ray casting against closed-form scenes and a brute-force reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanav.mapfile import GridMap, MapOrigin
from services.sim.core import World, cast_boxes, cast_circles, cast_grid
from services.sim.core.raycast import clearance_cells


def _angles(n: int) -> np.ndarray:
    return np.linspace(-math.pi, math.pi, n, endpoint=False)


def test_inside_a_circle_every_beam_reads_its_radius():
    n = 360
    ang = _angles(n)
    hits = cast_circles(
        np.full(n, 1.0),
        np.full(n, -2.0),
        ang,
        np.array([1.0]),
        np.array([-2.0]),
        np.array([2.5]),
        8.0,
    )
    np.testing.assert_allclose(hits.range_m, 2.5, rtol=0, atol=1e-12)
    # From the centre every beam meets the ring head-on.
    np.testing.assert_allclose(hits.cos_incidence, 1.0, atol=1e-12)


def test_circle_seen_from_outside_gives_the_near_side_and_tangent_misses():
    # Circle of radius 1 at (5, 0): the beam along +x hits at 4;
    # a beam at asin(1/5) is tangent; a little more misses.
    ang = np.array([0.0, math.asin(1 / 5) + 1e-6, math.pi])
    hits = cast_circles(
        np.zeros(3),
        np.zeros(3),
        ang,
        np.array([5.0]),
        np.array([0.0]),
        np.array([1.0]),
        8.0,
    )
    assert hits.range_m[0] == pytest.approx(4.0)
    assert math.isinf(hits.range_m[1]) and math.isinf(hits.range_m[2])


def test_wall_at_known_distance_and_angle_reads_d_over_cos():
    # A vertical wall of cells starting at x = 3.0 m; beams at angle θ from
    # the wall's normal read 3.0 / cos θ, with incidence cosine cos θ.
    res = 0.05
    solid = np.zeros((400, 200), dtype=bool)
    solid[:, 60:] = True
    theta = np.radians([0.0, 10.0, -30.0, 45.0, 60.0])
    x = np.full(theta.shape, 0.0)
    y = np.full(theta.shape, 10.0)
    hits = cast_grid(solid, res, x, y, theta, 8.0)
    np.testing.assert_allclose(hits.range_m, 3.0 / np.cos(theta), atol=1e-9)
    np.testing.assert_allclose(hits.cos_incidence, np.cos(theta), atol=1e-12)


def test_beam_beyond_max_range_reads_inf_and_solid_start_reads_zero():
    solid = np.zeros((10, 200), dtype=bool)
    solid[:, 190:] = True
    solid[5, 2] = True
    hits = cast_grid(
        solid, 0.05, np.array([0.5, 0.12]), np.array([0.27, 0.27]), np.zeros(2), 8.0
    )
    assert math.isinf(hits.range_m[0])  # the wall is at 9.0 m from x = 0.5
    assert hits.range_m[1] == 0.0


def _reference(solid, res, x, y, ang, max_range, step=1e-4):
    """Dense marching at 1/500 of a cell: slow but obviously right."""
    t = np.arange(0.0, max_range, step)
    out = np.full(x.shape, np.inf)
    for i in range(x.shape[0]):
        px = np.floor((x[i] + t * np.cos(ang[i])) / res).astype(int)
        py = np.floor((y[i] + t * np.sin(ang[i])) / res).astype(int)
        ok = (px >= 0) & (px < solid.shape[1]) & (py >= 0) & (py < solid.shape[0])
        hit = np.zeros_like(ok)
        hit[ok] = solid[py[ok], px[ok]]
        if hit.any():
            out[i] = t[np.argmax(hit)]
    return out


def test_grid_casting_matches_dense_marching_on_a_random_map():
    rng = np.random.default_rng(0)
    res = 0.05
    solid = rng.random((40, 50)) < 0.08
    n = 60
    x = rng.uniform(0.2, 2.3, n)
    y = rng.uniform(0.2, 1.8, n)
    free = ~solid[(y / res).astype(int), (x / res).astype(int)]
    x, y = x[free], y[free]
    ang = rng.uniform(-math.pi, math.pi, x.shape[0])
    hits = cast_grid(solid, res, x, y, ang, 3.0)
    ref = _reference(solid, res, x, y, ang, 3.0)
    both = np.isfinite(ref)
    assert np.array_equal(np.isfinite(hits.range_m), both)
    np.testing.assert_allclose(hits.range_m[both], ref[both], atol=2e-4)


def test_diagonal_beam_does_not_slip_between_touching_corners_of_one_cell():
    # A beam that clips a single cell's corner by 1 mm must stop there.
    res = 0.05
    solid = np.zeros((20, 20), dtype=bool)
    solid[10, 10] = True  # cell spans x, y in [0.5, 0.55]
    ang = np.array([math.atan2(0.501 - 0.0, 0.549 - 0.0)])
    hits = cast_grid(solid, res, np.array([0.0]), np.array([0.0]), ang, 2.0)
    assert np.isfinite(hits.range_m[0])


def test_box_faces_and_corners_in_closed_form():
    # Box 2 × 1 m centred at (4, 0), turned 90°: it spans x 3.5..4.5, y −1..1.
    ang = np.array([0.0, math.pi / 2, math.atan2(0.9, 3.5)])
    hits = cast_boxes(
        np.zeros(3),
        np.zeros(3),
        ang,
        np.array([4.0]),
        np.array([0.0]),
        np.array([math.pi / 2]),
        np.array([1.0]),
        np.array([0.5]),
        8.0,
    )
    assert hits.range_m[0] == pytest.approx(3.5)
    assert math.isinf(hits.range_m[1])
    assert hits.range_m[2] == pytest.approx(math.hypot(3.5, 0.9))
    assert hits.cos_incidence[0] == pytest.approx(1.0)


def test_world_casts_against_map_obstacles_and_moving_boxes_at_their_time():
    from services.sim.core import Box, Circle, MovingBox

    cells = np.zeros((100, 200), dtype=np.int8)
    cells[:, 180:] = 100  # wall at x = 9.0 - 1.0 = 8.0 m in the world
    grid = GridMap(cells=cells, resolution_m=0.05, origin=MapOrigin(x=-1.0, y=-2.5))
    mover = MovingBox(
        waypoints=((6.0, 0.0), (6.0, 10.0)), length_m=0.2, width_m=0.2, speed_m_s=1.0
    )
    world = World(
        grid,
        boxes=[Box(x=3.0, y=1.0, length_m=0.2, width_m=0.2)],
        circles=[Circle(x=2.0, y=-1.0, radius_m=0.5)],
        moving=[mover],
    )
    ang = np.array([0.0, 0.0, math.atan2(1.0, 3.0), math.atan2(-1.0, 2.0)])
    t = np.array([0.0, 5.0, 0.0, 0.0])
    hits = world.cast(np.zeros(4), np.zeros(4), ang, t, 8.0)
    assert hits.range_m[0] == pytest.approx(5.9)  # the mover, still at (6, 0)
    assert hits.range_m[1] == pytest.approx(8.0)  # the mover has walked off
    assert hits.range_m[2] == pytest.approx(
        math.hypot(3.0, 1.0) - 0.1 / math.cos(math.atan2(1.0, 3.0)), abs=1e-9
    )
    assert hits.range_m[3] == pytest.approx(math.hypot(2.0, 1.0) - 0.5)


@pytest.mark.parametrize("near_window_cells", [3.0, 17.5, 60.0, 1e9])
def test_windowed_casting_gives_the_same_hits_whatever_the_window(near_window_cells):
    # Sparse map, long beams: most resolve beyond the near window.
    rng = np.random.default_rng(1)
    res = 0.05
    solid = rng.random((160, 200)) < 0.002
    solid[0, :] = solid[-1, :] = solid[:, 0] = solid[:, -1] = True
    n = 400
    x = rng.uniform(0.5, 9.5, n)
    y = rng.uniform(0.5, 7.5, n)
    free = ~solid[(y / res).astype(int), (x / res).astype(int)]
    x, y = x[free], y[free]
    ang = rng.uniform(-math.pi, math.pi, x.shape[0])
    hits = cast_grid(solid, res, x, y, ang, 8.0, near_window_cells=near_window_cells)
    ref = _reference(solid, res, x[:60], y[:60], ang[:60], 8.0, step=2e-4)
    both = np.isfinite(ref)
    assert np.array_equal(np.isfinite(hits.range_m[:60]), both)
    np.testing.assert_allclose(hits.range_m[:60][both], ref[both], atol=4e-4)
    whole = cast_grid(solid, res, x, y, ang, 8.0, near_window_cells=1e9)
    np.testing.assert_array_equal(hits.range_m, whole.range_m)
    skipping = cast_grid(
        solid,
        res,
        x,
        y,
        ang,
        8.0,
        near_window_cells=near_window_cells,
        clearance=clearance_cells(solid),
    )
    np.testing.assert_array_equal(skipping.range_m, whole.range_m)
    np.testing.assert_array_equal(skipping.cos_incidence, whole.cos_incidence)
    assert np.isfinite(hits.range_m).mean() > 0.8
    assert (hits.range_m[np.isfinite(hits.range_m)] > 3.0).mean() > 0.3


def test_clearance_is_the_chebyshev_distance_to_the_nearest_solid_cell():
    solid = np.zeros((7, 9), dtype=bool)
    solid[3, 4] = True
    d = clearance_cells(solid, cap=10)
    rows, cols = np.indices(solid.shape)
    np.testing.assert_array_equal(d, np.maximum(abs(rows - 3), abs(cols - 4)))
