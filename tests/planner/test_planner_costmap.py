"""Costmap layers: static mapping, inflation decay, obstacle marking and clearing.

Cost values and the decay are costmap_2d's (``cost_values.h``,
``InflationLayer::computeCost``): cost = ⌊252 · exp(−k (d − r_inscribed))⌋.
"""

import math

import numpy as np
import pytest

from mecanav.se2 import Pose2
from services.planner.core import (
    FREE_SPACE,
    INSCRIBED,
    LETHAL,
    NO_INFORMATION,
    Costmap,
    Footprint,
    GlobalCostmap,
    GridGeometry,
    Inflation,
    InvalidInput,
    LocalCostmap,
    ObstacleLayer,
    Scan,
    downsample,
    inflate,
    inflation_cost,
    static_layer,
)
from services.planner.core.layered import combine

SEED = Inflation(
    inscribed_radius_m=0.2, inflation_radius_m=0.55, cost_scaling_factor=10
)


def closed_form(d: float) -> int:
    if d == 0.0:
        return 254
    if d <= 0.2:
        return 253
    if d > 0.55:
        return 0
    return math.floor(252 * math.exp(-10.0 * (d - 0.2)))


def test_seed_footprint_radii():
    fp = Footprint(length_m=0.4, width_m=0.4)
    assert fp.inscribed_radius_m == pytest.approx(0.2)
    assert fp.circumscribed_radius_m == pytest.approx(0.2 * math.sqrt(2))


def test_inflation_cost_matches_closed_form_at_known_distances():
    d = np.array([0.0, 0.1, 0.2, 0.25, 0.3, 0.4, 0.5, 0.55, 0.56, 1.0])
    expected = [closed_form(x) for x in d]
    assert inflation_cost(d, SEED).tolist() == expected
    # Worked values: 252·e^(−0.5) = 152.8, 252·e^(−3) = 12.5.
    assert expected[3] == 152 and expected[6] == 12


def test_inflate_around_one_lethal_cell_uses_cell_centre_distances():
    base = np.zeros((41, 41), dtype=np.uint8)
    base[20, 20] = LETHAL
    out = inflate(base, 0.05, SEED)
    for dr, dc in [(0, 0), (0, 3), (0, 5), (3, 4), (5, 5), (0, 10), (7, 7), (0, 11)]:
        d = 0.05 * math.hypot(dr, dc)
        assert out[20 + dr, 20 + dc] == closed_form(d), (dr, dc)
    assert base[20, 21] == 0, "inflate must not change its input"


def test_inflation_keeps_unknown_cells_unknown_unless_inscribed():
    base = np.full((21, 21), NO_INFORMATION, dtype=np.uint8)
    base[10, 10] = LETHAL
    out = inflate(base, 0.05, SEED)
    assert out[10, 12] == INSCRIBED  # 0.10 m: inside the inscribed radius
    assert out[10, 16] == NO_INFORMATION  # 0.30 m: an ordinary cost, stays unknown


def test_static_layer_maps_occupancy_to_costs():
    occ = np.array([[-1, 0, 64, 65, 100]], dtype=np.int8)
    assert static_layer(occ, 65).tolist() == [[255, 0, 0, 254, 254]]


def test_downsample_keeps_worst_known_cost_per_block():
    geo = GridGeometry(0.05, 1.0, 2.0, 4, 4)
    cost = np.array(
        [
            [0, 10, 255, 255],
            [3, 0, 255, 255],
            [254, 0, 0, 255],
            [0, 0, 7, 255],
        ],
        dtype=np.uint8,
    )
    small = downsample(Costmap(cost=cost, geometry=geo), 2)
    assert small.cost.tolist() == [[10, 255], [254, 7]]
    assert small.geometry.resolution_m == pytest.approx(0.1)
    assert (small.geometry.origin_x_m, small.geometry.origin_y_m) == (1.0, 2.0)


def one_beam(range_m: float, angle: float = 0.0) -> Scan:
    return Scan(
        ranges_m=np.array([range_m]),
        angles_rad=np.array([angle]),
        range_min_m=0.13,
        range_max_m=8.0,
    )


def layer() -> ObstacleLayer:
    geo = GridGeometry(0.05, -4.0, -4.0, 160, 160)
    return ObstacleLayer(geo, obstacle_range_m=2.5, raytrace_range_m=3.0)


def cell_at(lay: ObstacleLayer, x: float, y: float) -> int:
    r, c = lay.geometry.world_to_cell(x, y)
    return int(lay.cost[r, c])


def test_obstacle_layer_marks_hit_and_clears_cells_up_to_it():
    lay = layer()
    lay.update(one_beam(0.525), Pose2(0.0, 0.0, 0.0))
    assert cell_at(lay, 0.525, 0.0) == LETHAL
    lay.update(one_beam(1.525), Pose2(0.0, 0.0, 0.0))
    # The old hit lay between the robot and the new one: ray tracing clears it.
    assert cell_at(lay, 0.525, 0.0) == FREE_SPACE
    assert cell_at(lay, 1.525, 0.0) == LETHAL
    for x in np.arange(0.025, 1.5, 0.05):
        assert cell_at(lay, x, 0.0) == FREE_SPACE, x
    assert cell_at(lay, 1.625, 0.0) == NO_INFORMATION
    assert cell_at(lay, 0.025, 0.2) == NO_INFORMATION


def test_obstacle_layer_uses_laser_pose():
    lay = layer()
    lay.update(one_beam(1.0), Pose2(0.5, 0.5, math.pi / 2))
    assert cell_at(lay, 0.525, 1.5) == LETHAL


def test_hits_beyond_obstacle_range_clear_but_do_not_mark():
    lay = layer()
    lay.update(one_beam(2.725), Pose2(0.0, 0.0, 0.0))
    assert cell_at(lay, 2.725, 0.0) == NO_INFORMATION
    assert cell_at(lay, 2.675, 0.0) == FREE_SPACE


def test_no_return_clears_to_raytrace_range_only():
    lay = layer()
    lay.update(one_beam(math.inf), Pose2(0.0, 0.0, 0.0))
    assert cell_at(lay, 2.975, 0.0) == FREE_SPACE
    assert cell_at(lay, 3.025, 0.0) == NO_INFORMATION
    assert (lay.cost == LETHAL).sum() == 0


def test_short_and_nan_returns_are_ignored():
    lay = layer()
    scan = Scan(
        ranges_m=np.array([0.05, np.nan]),
        angles_rad=np.array([0.0, 1.0]),
        range_min_m=0.13,
        range_max_m=8.0,
    )
    lay.update(scan, Pose2(0.0, 0.0, 0.0))
    assert (lay.cost != NO_INFORMATION).sum() == 0


def test_scan_with_mismatched_arrays_is_rejected():
    with pytest.raises(InvalidInput, match="scan ranges and angles"):
        Scan(ranges_m=np.ones(3), angles_rad=np.ones(4), range_min_m=0.1, range_max_m=8)


def ring_scan(radius_m: float, n: int = 360) -> Scan:
    angles = np.linspace(-math.pi, math.pi, n, endpoint=False)
    return Scan(
        ranges_m=np.full(n, radius_m), angles_rad=angles, range_min_m=0.1, range_max_m=8
    )


def test_global_costmap_bounded_update_equals_full_recompute():
    rng = np.random.default_rng(0)
    occ = np.zeros((200, 200), dtype=np.int8)
    occ[rng.integers(0, 200, 40), rng.integers(0, 200, 40)] = 100
    occ[:20, :20] = -1
    geo = GridGeometry(0.05, 0.0, 0.0, 200, 200)
    fp = Footprint(length_m=0.4, width_m=0.4)
    gc = GlobalCostmap(
        occ,
        geo,
        footprint=fp,
        occupied_threshold=65,
        obstacle_range_m=2.5,
        raytrace_range_m=3.0,
        inflation_radius_m=0.55,
        cost_scaling_factor=10.0,
    )
    gc.update_scan(ring_scan(1.2), Pose2(5.0, 5.0, 0.0))
    gc.update_scan(ring_scan(2.0), Pose2(3.0, 6.0, 0.0))
    expected = inflate(combine(static_layer(occ, 65), gc.obstacle_cost), 0.05, SEED)
    np.testing.assert_array_equal(gc.costmap().cost, expected)
    # The map's own walls survive clearing rays (costmap_2d updateWithMax).
    assert (gc.costmap().cost[static_layer(occ, 65) == LETHAL] == LETHAL).all()


def test_local_costmap_rolls_and_keeps_obstacles_in_place():
    local = LocalCostmap(
        width_m=7.0,
        height_m=7.0,
        resolution_m=0.05,
        footprint=Footprint(length_m=0.4, width_m=0.4),
        obstacle_range_m=2.5,
        raytrace_range_m=3.0,
        inflation_radius_m=0.55,
        cost_scaling_factor=10.0,
    )
    local.update_pose(Pose2(0.0, 0.0))
    local.update_scan(one_beam(1.525), Pose2(0.0, 0.0, 0.0))
    before = local.costmap()
    assert before.cost_at(np.array([1.525]), np.array([0.0]))[0] == LETHAL
    local.update_pose(Pose2(1.0, 0.7))
    after = local.costmap()
    assert after.geometry.origin_x_m == pytest.approx(before.geometry.origin_x_m + 1.0)
    assert after.cost_at(np.array([1.525]), np.array([0.0]))[0] == LETHAL
    # Unseen cells count as free in the window (track_unknown_space false).
    assert after.cost_at(np.array([3.5]), np.array([3.0]))[0] == FREE_SPACE
    local.clear()
    assert (local.costmap().cost == FREE_SPACE).all()


def test_costs_translate_to_display_occupancy_like_costmap_2d():
    from services.planner.core import to_occupancy

    cost = np.array([0, 1, 128, 252, 253, 254, 255], dtype=np.uint8)
    assert to_occupancy(cost).tolist() == [0, 1, 1 + 97 * 127 // 251, 98, 99, 100, -1]


def test_global_costmap_snapshots_do_not_change_after_later_scans():
    occ = np.zeros((100, 100), dtype=np.int8)
    gc = GlobalCostmap(
        occ,
        GridGeometry(0.05, 0.0, 0.0, 100, 100),
        footprint=Footprint(length_m=0.4, width_m=0.4),
        occupied_threshold=65,
        obstacle_range_m=2.5,
        raytrace_range_m=3.0,
        inflation_radius_m=0.55,
        cost_scaling_factor=10.0,
    )
    before = gc.costmap()
    assert gc.costmap() is before  # nothing changed: the same snapshot
    gc.update_scan(ring_scan(1.0), Pose2(2.5, 2.5, 0.0))
    after = gc.costmap()
    assert (before.cost == 0).all()
    assert (after.cost == LETHAL).sum() > 0
    with pytest.raises(ValueError):
        after.cost[0, 0] = 1
