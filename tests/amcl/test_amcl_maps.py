"""Global localization on maps it was not made for: random tours of any map."""

from __future__ import annotations

import numpy as np
import pytest

from harness.amcl import bench
from harness.amcl import scenario as sc
from mecanav.shared_data import find_shared

DEPOT = find_shared("maps") / "depot" / "depot.yaml"


def test_a_random_tour_keeps_its_clearance_all_the_way(lab):
    rng = np.random.default_rng(3)
    waypoints = sc.random_tour(lab, rng, 15.0, clearance_m=0.4)
    poses = sc.drive(waypoints, 30.0)  # out and back
    for a in np.linspace(0.0, 2 * np.pi, 8, endpoint=False):
        x = poses[:, 0] + 0.39 * np.cos(a)
        y = poses[:, 1] + 0.39 * np.sin(a)
        assert lab.is_free(x, y).all()
    loop = np.vstack([waypoints, waypoints[:1]])
    legs = np.hypot(*np.diff(loop, axis=0).T)
    assert legs.sum() > 2 * 14.0 and legs.max() <= 4.0 + 1e-9


def test_a_map_with_no_room_to_drive_is_refused(mount):
    cramped = sc.SyntheticMap(
        occupancy=np.full((10, 10), 100, np.int8),
        resolution_m=0.05,
        origin=sc.Pose2(),
    )
    cramped.occupancy.setflags(write=True)
    cramped.occupancy[4:6, 4:6] = 0
    with pytest.raises(ValueError, match="clear of the map's walls"):
        sc.random_tour(cramped.grid(), np.random.default_rng(0), 5.0)


@pytest.mark.slow
@pytest.mark.skipif(not DEPOT.exists(), reason=f"{DEPOT} is not there")
def test_on_the_depot_hall_global_localization_is_never_confidently_wrong(mount):
    # A real ROS map (Nav2's depot: shelving blocks, a large open floor).
    plan = bench.Plan(map_seeds=4)
    fig = bench.map_runs(bench.AmclConfig(), DEPOT, mount, plan, lambda _: None)
    assert fig.confidently_wrong == 0
    assert (fig.converge_m <= plan.global_budget_m).sum() >= 3
