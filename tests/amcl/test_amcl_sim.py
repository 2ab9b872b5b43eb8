"""AMCL on the real stack in the simulator: finds the robot alone, then tracks it.

sim (firmware in the loop) + base_driver + lidar + imu_bridge + fusion + amcl
as processes at 2× real time on the lab world, AMCL on the world's own map
file (``[amcl] map_path``; the chair, the box and the walking person are not
in it). One run: AMCL starts with no pose (global localization) while the
robot drives round the table, then gets a rough ``initialpose`` and drives
on. Poses are judged against ``sim/truth`` at their stamps.
"""

from __future__ import annotations

import numpy as np
import pytest

from harness.amcl.simrun import LAB_LOOP, SimRun

pytestmark = [
    pytest.mark.slow,
    pytest.mark.timeout(180),
    pytest.mark.needs_firmware,
]

GLOBAL_BUDGET_M = 8.0
WATCH_M = 1.0
TRACK_M = 4.0
# Where rviz's "2D Pose Estimate" might put it: 0.3 m and 8.6° off.
OFFSET = (0.25, -0.17, 0.15)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    with SimRun(world="lab", speed=2.0, run_dir=tmp_path_factory.mktemp("amcl")) as sim:
        start_m = sim.track.travel_now()
        since = sim.now_ns()

        def converged() -> bool:
            return bool(sim.track.judged(since).converged.any())

        target = sim.drive(LAB_LOOP, 0, GLOBAL_BUDGET_M, until=converged)
        target = sim.drive(LAB_LOOP, target, WATCH_M)
        sim.catch_up(sim.now_ns())
        found = sim.track.judged(since)
        found_report = sim.report(since)

        t = sim.track.latest_truth()
        dx, dy, dyaw = OFFSET
        sim.initial_pose(t[1] + dx, t[2] + dy, t[3] + dyaw, 0.3, 0.2)
        sim.settle(0.5)
        since = sim.now_ns()
        sim.drive(LAB_LOOP, target, TRACK_M)
        sim.catch_up(sim.now_ns())
        tracked = sim.track.judged(since)
        tracked_report = sim.report(since)
    return {
        "found": found,
        "start_m": start_m,
        "found_report": found_report,
        "tracked": tracked,
        "tracked_report": tracked_report,
    }


def test_amcl_finds_the_robot_without_an_initial_pose_and_is_never_wrong(run):
    found = run["found"]
    why = run["found_report"]
    flagged = np.flatnonzero(found.converged)
    assert flagged.size, f"no convergence within {GLOBAL_BUDGET_M} m\n{why}"
    travel = found.travel_m[flagged[0]] - run["start_m"]
    assert travel <= GLOBAL_BUDGET_M, f"converged after {travel:.1f} m\n{why}"
    # Never confidently wrong: every converged pose is within 0.5 m.
    off = found.xy_m[flagged]
    assert off.max() < 0.5, f"converged poses off by {off.round(2)}\n{why}"
    # And once converged it tracks: the last metre within 0.10 m.
    assert off[-1] < 0.10, f"converged poses off by {off.round(2)}\n{why}"


def test_amcl_tracks_the_truth_within_10cm_after_a_rough_initial_pose(run):
    tracked = run["tracked"]
    why = run["tracked_report"]
    assert tracked.travel_m[-1] - tracked.travel_m[0] > TRACK_M - 0.5, why
    flagged = np.flatnonzero(tracked.converged)
    assert flagged.size, f"never converged after the initial pose\n{why}"
    # Converged within the first metre of the drive ...
    assert tracked.travel_m[flagged[0]] - tracked.travel_m[0] < 1.0, why
    # ... and from then on it tracks: at the end within 0.10 m and 5°, the
    # median within 0.05 m. A single pose may stray further when the loaded
    # machine delays odometry (seen: 0.13 m, back to 0.02 m at the next).
    off = tracked.xy_m[flagged[0] :]
    detail = f"poses off by {off.round(3)}\n{why}"
    assert off[-1] < 0.10, detail
    assert np.degrees(tracked.yaw_rad[-1]) < 5.0, detail
    assert np.median(off) < 0.05, detail
    assert off.max() < 0.25, detail
    assert tracked.converged[-1], detail
