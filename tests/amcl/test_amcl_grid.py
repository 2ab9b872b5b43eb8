"""Preparing the occupancy grid: thresholds, distance field, free space, errors."""

from __future__ import annotations

import numpy as np
import pytest

from mecanav.se2 import Pose2
from services.amcl.core import MapError, build_grid


def grid_of(occ, **kw):
    args = dict(occupied_min=65, free_max=19, max_dist_m=0.5)
    args.update(kw)
    return build_grid(occ, 0.05, Pose2(x=-1.0, y=2.0), **args)


def test_thresholds_split_cells_like_map_server():
    occ = np.array([[0, 19, 20, 64], [65, 100, -1, 0]], np.int8)
    g = grid_of(occ)
    np.testing.assert_array_equal(g.free, [[1, 1, 0, 0], [0, 0, 0, 1]])
    np.testing.assert_array_equal(g.blocked, ~g.free)


def test_distance_field_is_euclidean_and_capped():
    occ = np.zeros((30, 30), np.int8)
    occ[10, 10] = 100
    g = grid_of(occ)
    inner = g.obstacle_dist_m[1:-1, 1:-1]
    assert inner[10, 10] == 0.0
    assert inner[10, 13] == pytest.approx(0.15)
    assert inner[13, 14] == pytest.approx(0.25)  # 3-4-5 triangle
    assert inner[29, 29] == pytest.approx(0.5)  # capped
    assert (g.obstacle_dist_m[0, :] == 0.5).all()  # off-map border


def test_distance_at_reads_map_frame_points_through_the_origin():
    occ = np.zeros((30, 30), np.int8)
    occ[10, 10] = 100
    g = grid_of(occ)
    # Cell (10, 10) centre in the map frame: origin + 10.5 cells.
    x, y = -1.0 + 10.5 * 0.05, 2.0 + 10.5 * 0.05
    np.testing.assert_allclose(
        g.distance_at(np.array([x, x + 0.15, -50.0]), np.array([y, y, y])),
        [0.0, 0.15, 0.5],
        atol=1e-6,
    )


def test_free_space_samples_land_only_in_free_cells(box_grid):
    occ = box_grid(20, 20)
    occ[5:15, 5:15] = -1
    g = grid_of(occ)
    poses = g.sample_free(5000, np.random.default_rng(0))
    u, v = g.to_grid(poses[:, 0], poses[:, 1])
    assert g.free[np.floor(v).astype(int), np.floor(u).astype(int)].all()
    assert poses[:, 2].min() >= -np.pi and poses[:, 2].max() < np.pi


@pytest.mark.parametrize(
    ("occ", "kw", "message"),
    [
        (np.zeros(5, np.int8), {}, "2-D grid"),
        (np.zeros((4, 4), np.float32), {}, "integer cells"),
        (np.full((4, 4), 101, np.int16), {}, "values -1..100, got 101 at row 0"),
        (np.full((4, 4), 100, np.int8), {}, "at least one free cell"),
        (np.zeros((4, 4), np.int8), {"free_max": 70}, "free_max < occupied_min"),
    ],
)
def test_broken_grids_fail_saying_what_was_expected(occ, kw, message):
    with pytest.raises(MapError, match=message):
        grid_of(occ, **kw)


def test_bad_resolution_fails():
    with pytest.raises(MapError, match="resolution_m"):
        build_grid(
            np.zeros((4, 4), np.int8),
            0.0,
            Pose2(),
            occupied_min=65,
            free_max=19,
            max_dist_m=2.0,
        )


def test_is_free_tells_free_cells_from_walls_unknown_and_off_the_map():
    occ = np.full((4, 6), 0, np.int8)
    occ[:, 0] = 100
    occ[3, :] = -1
    grid = build_grid(
        occ, 0.5, Pose2(x=1.0), occupied_min=65, free_max=19, max_dist_m=2.0
    )
    x = np.array([1.75, 1.25, 2.25, 2.25, 0.5, 4.2])
    y = np.array([0.25, 0.25, 1.25, 1.75, 0.25, 0.25])
    assert grid.is_free(x, y).tolist() == [True, False, True, False, False, False]


def test_walls_that_read_unknown_are_told_apart_from_walls():
    # A greyscale map under its own thresholds: its walls read unknown.
    occ = np.zeros((20, 20), np.int8)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 100
    assert grid_of(occ).unknown_edge_share == 0.0
    walls = occ == 100
    occ[walls] = -1
    grey = grid_of(occ)
    assert grey.unknown_edge_share == 1.0
    # amcl's way: no obstacle to match; "auto" (the default) takes them as walls.
    inside = (np.array([-0.5]), np.array([2.075]))  # the cell beside a wall
    assert grid_of(occ).distance_at(*inside)[0] == pytest.approx(0.5)
    assert grid_of(occ, unknown_walls="auto").distance_at(*inside)[0] < 0.11
    occ[0, :] = 100  # one wall of four
    assert grid_of(occ).unknown_edge_share == pytest.approx(0.75, abs=0.05)
