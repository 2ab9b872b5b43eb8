"""Sensor models and ray casting against maps whose distances are known.

Likelihood field: Probabilistic Robotics table 6.3 with amcl's terms
(pz = z_hit·exp(-d²/2σ²) + z_rand/range_max); beam model: table 6.1.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.amcl import scenario as sc
from mecanav.se2 import Pose2
from services.amcl.config import LaserConfig
from services.amcl.core import (
    BeamModel,
    LikelihoodField,
    Scan,
    ScanError,
    build_grid,
    cast_rays,
    select_beams,
)

RES = 0.05


def one_obstacle_grid():
    occ = np.zeros((41, 41), np.int8)
    occ[20, 20] = 100  # centre of this cell is (1.025, 1.025)
    return build_grid(occ, RES, Pose2(), occupied_min=65, free_max=19, max_dist_m=2.0)


def one_beam(range_m: float, max_range: float = 8.0) -> Scan:
    return Scan(
        ranges_m=np.array([range_m], np.float32),
        angles_rad=np.array([0.0]),
        range_min_m=0.1,
        range_max_m=max_range,
    )


@pytest.mark.parametrize("combine", ["log_sum", "cubes"])
@pytest.mark.parametrize("cells_away", [0, 3, 8, 50])
def test_likelihood_field_at_known_distances_matches_the_formula(combine, cells_away):
    grid = one_obstacle_grid()
    cfg = LaserConfig(combine=combine)
    model = LikelihoodField(grid, cfg)
    # A beam of 0.5 m along +x ending at the centre of the cell `cells_away`
    # to the right of the obstacle: EDT distance cells_away·res, capped at 2 m.
    end_x = 1.025 + cells_away * RES
    particle = np.array([[end_x - 0.5, 1.025, 0.0]])
    beams = select_beams(one_beam(0.5), cfg.max_beams, Pose2())
    d = min(cells_away * RES, 2.0)
    pz = cfg.z_hit * math.exp(-(d * d) / (2 * cfg.sigma_hit**2)) + cfg.z_rand / 8.0
    want = math.log(pz) if combine == "log_sum" else math.log1p(pz**3)
    got = model.log_likelihood(particle, beams)[0]
    assert got == pytest.approx(want, rel=1e-5)


def test_likelihood_field_skips_beams_without_a_return():
    grid = one_obstacle_grid()
    model = LikelihoodField(grid, LaserConfig())
    beams = select_beams(one_beam(np.inf), 60, Pose2())
    assert model.log_likelihood(np.array([[0.5, 0.5, 0.0]]), beams)[0] == 0.0


def test_off_map_end_points_read_the_capped_distance():
    grid = one_obstacle_grid()
    cfg = LaserConfig()
    model = LikelihoodField(grid, cfg)
    beams = select_beams(one_beam(5.0), 60, Pose2())
    pz = cfg.z_hit * math.exp(-4.0 / (2 * 0.04)) + cfg.z_rand / 8.0
    got = model.log_likelihood(np.array([[1.0, 1.0, 0.0]]), beams)[0]
    assert got == pytest.approx(math.log(pz), rel=1e-5)


@pytest.mark.parametrize("model_name", ["likelihood_field", "beam"])
def test_scan_from_the_true_pose_is_likelier_than_from_nearby_poses(
    lab, mount, model_name
):
    # Issue 8: the true pose beats poses 0.2 m / 10° away.
    cfg = LaserConfig(model=model_name)
    model = LikelihoodField(lab, cfg) if model_name != "beam" else BeamModel(lab, cfg)
    rng = np.random.default_rng(0)
    truth = sc.drive(sc.LAB_LOOP, 20.0)[::20]
    tour = sc.simulate(lab, truth, mount, rng)
    ten = math.radians(10.0)
    offsets = np.array(
        [
            [0.2, 0, 0],
            [-0.2, 0, 0],
            [0, 0.2, 0],
            [0, -0.2, 0],
            [0, 0, ten],
            [0, 0, -ten],
        ]
    )
    for i, pose in enumerate(truth):
        beams = select_beams(tour.scan(i), cfg.max_beams, mount)
        cands = np.vstack([pose, pose + offsets])
        ll = model.log_likelihood(cands, beams)
        assert ll[0] > ll[1:].max(), (i, ll)


def test_beam_model_single_beam_matches_the_formula(box_grid):
    occ = box_grid(rows=40, cols=60)
    grid = build_grid(occ, RES, Pose2(), occupied_min=65, free_max=19, max_dist_m=2.0)
    cfg = LaserConfig(model="beam", combine="log_sum", sigma_hit=0.2)
    model = BeamModel(grid, cfg)
    # From x = 1.0 facing +x the wall (column 59) starts at 2.95 m: 1.95 m.
    expected = 1.95
    # (Away from z = 0, where the z_short switch makes the casting's
    # sub-millimetre error visible.)
    for r_obs in (1.5, 1.8, 2.1, 2.3):
        beams = select_beams(one_beam(r_obs), 60, Pose2())
        z = r_obs - expected
        pz = cfg.z_hit * math.exp(-z * z / (2 * cfg.sigma_hit**2))
        if z < 0:
            pz += cfg.z_short * cfg.lambda_short * math.exp(-cfg.lambda_short * r_obs)
        pz += cfg.z_rand / 8.0
        got = model.log_likelihood(np.array([[1.0, 1.0, 0.0]]), beams)[0]
        assert got == pytest.approx(math.log(pz), abs=2e-3), r_obs


def test_ray_casting_hits_walls_at_known_ranges(box_grid):
    occ = box_grid(rows=40, cols=60)
    grid = build_grid(occ, RES, Pose2(), occupied_min=65, free_max=19, max_dist_m=2.0)
    # Inner faces: x = 0.05 and 2.95, y = 0.05 and 1.95.
    r = cast_rays(
        grid,
        np.full(4, 1.0),
        np.full(4, 1.0),
        np.array([0.0, np.pi / 2, np.pi, -np.pi / 2]),
        8.0,
    )
    np.testing.assert_allclose(r, [1.95, 0.95, 0.95, 0.95], atol=2e-3)
    diag = cast_rays(grid, 1.0, 1.0, np.arctan2(0.95, 0.95), 8.0)
    assert float(diag) == pytest.approx(0.95 * math.sqrt(2), abs=RES)


def test_ray_casting_stops_at_unknown_cells_and_returns_max_range_off_map():
    occ = np.zeros((20, 40), np.int8)
    occ[:, 30] = -1  # unknown column from x = 1.5
    grid = build_grid(occ, RES, Pose2(), occupied_min=65, free_max=19, max_dist_m=2.0)
    r = cast_rays(
        grid, np.array([0.5, 0.5]), np.array([0.5, 0.5]), np.array([0.0, np.pi]), 8.0
    )
    np.testing.assert_allclose(r, [1.0, 8.0], atol=2e-3)
    short = cast_rays(grid, 0.5, 0.5, 0.0, 0.6)
    assert float(short) == pytest.approx(0.6)


def test_ray_casting_respects_a_rotated_map_origin(box_grid):
    occ = box_grid(rows=40, cols=60)
    origin = Pose2(x=3.0, y=-1.0, yaw=math.pi / 2)
    grid = build_grid(occ, RES, origin, occupied_min=65, free_max=19, max_dist_m=2.0)
    # Grid point (1, 1) is map point origin ⊕ (1, 1); grid +x is map +y.
    p = origin.compose(Pose2(x=1.0, y=1.0))
    r = cast_rays(grid, p.x, p.y, math.pi / 2, 8.0)
    assert float(r) == pytest.approx(1.95, abs=2e-3)


def test_select_beams_steps_like_amcl_and_reads_short_ranges_as_max():
    ranges = np.full(360, 2.0, np.float32)
    ranges[6] = 0.05  # below range_min
    ranges[12] = np.inf
    scan = Scan(
        ranges_m=ranges,
        angles_rad=np.radians(np.arange(360.0)),
        range_min_m=0.13,
        range_max_m=8.0,
    )
    beams = select_beams(scan, 60, Pose2())
    # amcl: step (360 - 1) // (60 - 1) = 6, beams 0, 6, ..., 354.
    np.testing.assert_allclose(beams.bearing_rad, np.radians(np.arange(0, 360, 6.0)))
    assert beams.range_m[1] == 8.0 and beams.range_m[2] == 8.0
    assert beams.is_return.sum() == 58


def test_select_beams_rejects_mismatched_arrays():
    scan = Scan(
        ranges_m=np.ones(10, np.float32),
        angles_rad=np.zeros(9),
        range_min_m=0.1,
        range_max_m=8.0,
    )
    with pytest.raises(ScanError, match="equal length"):
        select_beams(scan, 60, Pose2())
    inverted = Scan(
        ranges_m=np.ones(3, np.float32),
        angles_rad=np.zeros(3),
        range_min_m=1.0,
        range_max_m=0.5,
    )
    with pytest.raises(ScanError, match="range_min < range_max"):
        select_beams(inverted, 60, Pose2())
