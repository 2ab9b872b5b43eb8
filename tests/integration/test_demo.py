"""``mecanav demo --headless`` end to end: the report it writes, asserted.

The whole stack in child processes on the lab (8 m × 6 m) in sim time:
explore and map with SLAM, save the map, AMCL from no initial pose, four
goals past two boxes spawned after mapping. The figures come from the
simulator's truth (``sim/truth``, ``sim/collisions``), not from the services'
own estimates.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from harness.demo.frames import MapFrame
from harness.demo.score import score_map
from mecanav.mapfile import GridMap, MapOrigin
from mecanav.se2 import Pose2
from services.sim.worlds import load_world
from tests.conftest import REPO

# Real time: on this shared two-core machine SLAM skips scans above 1x and
# maps the room crooked. Even at 1x it does when the machine is saturated: the
# map agreement measured 0.955 on a quieter run and 0.74 (the map turned by
# ~10°) during a full-suite run beside other engineers' stacks.
SPEED = "1"
# Sim seconds of exploration: the lab is mapped to ~0.93 by then; the default
# 300 s adds small corners.
BUDGET_S = "150"


def as_slam_saw_it(truth: GridMap, start: Pose2) -> GridMap:
    """The true grid in SLAM's frame (origin at ``start``), cells unchanged."""
    o = truth.origin
    c, s = math.cos(start.yaw), math.sin(start.yaw)
    dx, dy = o.x - start.x, o.y - start.y
    return GridMap(
        cells=truth.cells,
        resolution_m=truth.resolution_m,
        origin=MapOrigin(x=c * dx + s * dy, y=-s * dx + c * dy, yaw=o.yaw - start.yaw),
    )


def test_a_perfect_map_in_slams_frame_agrees_everywhere_and_an_empty_one_nowhere():
    lab = load_world("lab")
    start = Pose2(lab.start.x, lab.start.y, 0.0)
    frame = MapFrame(start)
    perfect = score_map(lab.grid, as_slam_saw_it(lab.grid, start), frame)
    assert perfect.agreement == 1.0
    # Free cells of the 8 × 6 m lab less the table and cupboards, and the walls.
    assert 12_000 < perfect.cells < 19_200
    unknown = GridMap(
        cells=np.full_like(lab.grid.cells, -1), resolution_m=0.05, origin=MapOrigin()
    )
    assert score_map(lab.grid, unknown, frame).agreement == 0.0


def test_a_map_half_a_metre_off_disagrees_at_the_walls():
    lab = load_world("lab")
    start = Pose2(lab.start.x, lab.start.y, 0.0)
    shifted = as_slam_saw_it(lab.grid, Pose2(start.x + 0.5, start.y, 0.0))
    score = score_map(lab.grid, shifted, MapFrame(start))
    assert score.occupied_agreement < 0.7  # the walls along x still agree
    assert score.agreement < 0.9


@pytest.mark.slow
@pytest.mark.timeout(540)
@pytest.mark.needs_firmware
@pytest.mark.flaky(reruns=0)  # four minutes a run: no reruns
def test_the_demo_maps_the_lab_localizes_from_nothing_and_reaches_every_goal(tmp_path):
    run = subprocess.run(
        [
            sys.executable, "-m", "mecanav", "demo", "--headless",
            "--world", "lab", "--speed", SPEED, "--budget", BUDGET_S,
            "--out", str(tmp_path),
        ],
        cwd=REPO, capture_output=True, text=True, timeout=520,
    )  # fmt: skip
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    print(run.stdout)  # the phases' lines, shown with -s or on failure
    for phase in ("phase 1/4 done", "phase 2/4 done", "phase 3/4 done"):
        assert phase in run.stdout
    assert "console: http://127.0.0.1:" in run.stdout
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["bench"] == "demo"
    m = {name: metric["value"] for name, metric in report["metrics"].items()}
    assert m["map_agreement"] >= 0.90, m
    assert m["localization_converged"] == 1.0, m
    # With de-skewed scans 2.2-11.7 cm over four runs (7-19 cm before, on maps
    # drawn from smeared revolutions); most of it is the SLAM map's own error
    # against the world, which the goals are given in.
    assert m["localization_error_m"] < 0.20, m
    assert m["goals_succeeded"] == m["goals_reached"] == m["goals_total"] == 4, m
    # AMCL's error + the planner's 5 cm tolerance: 0.8-13.4 cm over four runs.
    assert m["final_error_max_m"] <= 0.20, m
    assert m["final_error_median_m"] < 0.12, m
    assert m["collisions"] == 0, m
    html = (tmp_path / "report.html").read_text()
    assert 'src="map.png"' in html and 'src="localization.png"' in html
    assert (tmp_path / "map.png").stat().st_size > 1000
    assert (tmp_path / "map.yaml").exists()
