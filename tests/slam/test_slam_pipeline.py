"""The whole Slam: a 360° lidar without odometry, and the first Intel scans."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from slam_synthetic import cast, room

from mecanav.se2 import Pose2
from services.slam.config import SlamConfig
from services.slam.core import ScanError, Slam
from services.slam.core.grid import GridUpdate
from services.slam.core.render import Splat, render
from services.slam.datasets import (
    find_datasets,
    read_carmen,
    read_relations,
    relations_error,
)

REPO = Path(__file__).resolve().parents[2]
DATASETS = find_datasets(REPO)


def test_tracks_a_360_degree_lidar_without_odometry():
    """A Delta-2A-like scanner (360 beams, 0.13-8 m, about 7 Hz) moving 5 cm
    and 2° per scan through the room: tracked by scan matching alone, within
    a cell (5 cm grid built from these few scans only) and a degree."""
    angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    cfg = SlamConfig(laser_min_dist=0.13, laser_max_dist=8.0)
    slam = Slam(cfg)
    truth = []
    for k in range(60):
        pose = np.array([-2.013 + 0.05 * k, -0.987 + 0.02 * k, math.radians(2.0 * k)])
        truth.append(pose)
        ranges = cast(room(), pose, angles, 8.0)
        slam.add_scan(10**9 + k * 140_000_000, ranges, angles, None)
    slam.optimize()
    est = slam.poses().xyyaw
    truth = np.array(truth)
    # The map frame is the first pose: compare motion relative to it.
    from mecanav.se2 import between

    rel_est = between(est[0], est)
    rel_true = between(truth[0], truth)
    assert np.hypot(*(rel_est[:, :2] - rel_true[:, :2]).T).max() < 0.05
    assert np.degrees(np.abs(rel_est[:, 2] - rel_true[:, 2])).max() < 1.0
    grid = slam.grid()
    assert grid.cells.dtype == np.int8
    known = grid.cells[grid.cells >= 0]
    assert (grid.cells == -1).any() and (known >= 65).any() and (known <= 25).any()


def test_stamps_must_increase():
    slam = Slam(SlamConfig())
    angles = np.linspace(-1, 1, 10)
    slam.add_scan(5, np.ones(10), angles, Pose2())
    with pytest.raises(ScanError, match="increase"):
        slam.add_scan(5, np.ones(10), angles, Pose2())
    with pytest.raises(ScanError, match="shapes"):
        slam.add_scan(6, np.ones(10), angles[:5], Pose2())


@pytest.mark.skipif(
    not (DATASETS / "intel" / "intel.recon.clf.gz").exists(),
    reason=f"no Intel log at {DATASETS}/intel (shared/datasets beside the repo)",
)
def test_first_intel_scans_beat_raw_odometry_on_the_relations_inside_them():
    """First 600 scans of the Intel lab and the 47 relations (Kümmerle et al.
    2009) inside them: raw odometry is off by about 1.5° there, ours must be
    under a third of that, and the translation error under 5 cm."""
    log = read_carmen(DATASETS / "intel" / "intel.recon.clf.gz")
    rel = read_relations(DATASETS / "intel" / "intel.relations")
    n = 600
    slam = Slam(SlamConfig(laser_min_dist=0.1, laser_max_dist=20.0))
    for i in range(n):
        slam.add_scan(
            int(log.stamps_ns[i]),
            log.ranges_m[i],
            log.angles_rad,
            Pose2(*map(float, log.odom_xyyaw[i])),
        )
    slam.optimize()
    traj = slam.poses()
    ours = relations_error(traj.stamps_ns, traj.xyyaw, rel)
    odom = relations_error(log.stamps_ns[:n], log.odom_xyyaw[:n], rel)
    assert ours.count == odom.count >= 40
    assert ours.rot_mean_deg < 0.3 * odom.rot_mean_deg
    assert ours.trans_mean_m < 0.05


def test_a_building_larger_than_the_canvas_is_mapped_whole():
    """A 2 × 2 m canvas (map_size 40 cells) and the 8 × 6 m room: the map
    grows to every cell the scans reached, with the room's walls in it at
    their place (the map frame is the first pose)."""
    angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    cfg = SlamConfig(laser_min_dist=0.13, laser_max_dist=8.0, map_size=40)
    slam = Slam(cfg)
    start = np.array([-2.0, -1.0, 0.0])
    for k in range(30):
        pose = start + np.array([0.05 * k, 0.02 * k, 0.0])
        slam.add_scan(10**9 + k * 140_000_000, cast(room(), pose, angles, 8.0), angles)
    grid = slam.grid()
    rows, cols = grid.cells.shape
    assert cols * grid.resolution_m > 7.5 and rows * grid.resolution_m > 5.5
    # The east wall, x = 4 m in the room, is 6 m east of the first pose.
    col = int((6.0 - grid.origin_x_m) / grid.resolution_m)
    row = int((1.0 - grid.origin_y_m) / grid.resolution_m)
    assert grid.cells[row - 2 : row + 3, col - 2 : col + 3].max() >= 65


def test_a_map_that_would_outgrow_what_can_be_saved_keeps_to_the_canvas():
    update = GridUpdate.from_probabilities(0.4, 0.7, 0.12, 0.97)
    near = Splat(np.array([3]), np.array([4]), np.array([2.0]))
    astray = Splat(np.array([10**6]), np.array([10**6]), np.array([2.0]))
    grid = render([near, astray], (20, 30), 0.05, np.zeros(2), update)
    assert grid.cells.shape == (20, 30)
    assert grid.cells[3, 4] > 65 and (grid.cells >= 0).sum() == 1
