"""Offline replay of a CARMEN log: TUM trajectory and ROS map_server files."""

from __future__ import annotations

import math

import numpy as np
import pytest
from slam_synthetic import cast, room

from harness.slam.bench import find_logs
from mecanav.cli import main
from mecanav.mapfile import load_map
from services.slam.config import SlamConfig
from services.slam.core import Trajectory
from services.slam.datasets import read_tum
from services.slam.replay import replay_carmen, write_tum


def _write_log(path, n: int) -> list[str]:
    """A FLASER log of a robot crossing the room (181 beams, 1° apart)."""
    angles = -math.pi / 2 + np.arange(181) * math.pi / 180
    stamps = []
    lines = []
    for k in range(n):
        pose = np.array([-2.013 + 0.06 * k, -0.987 + 0.01 * k, 0.02 * k])
        ranges = cast(room(), pose, angles, 8.0)
        text = " ".join(f"{r:.3f}" if np.isfinite(r) else "81.91" for r in ranges)
        us = 1_134_864_629_100_000 + 210_000 * k
        stamp = f"{us // 1_000_000}.{us % 1_000_000:06d}"
        stamps.append(stamp)
        x, y, th = pose
        lines.append(
            f"FLASER 181 {text} {x:.6f} {y:.6f} {th:.6f} {x:.6f} {y:.6f} {th:.6f} "
            f"{stamp} host 0.0\n"
        )
    path.write_text("".join(lines))
    return stamps


def test_replay_writes_one_tum_line_per_scan_and_a_map_server_map(tmp_path):
    log = tmp_path / "room.clf"
    stamps = _write_log(log, 25)
    out = tmp_path / "out"
    cfg = SlamConfig(laser_min_dist=0.1, laser_max_dist=8.0, map_size=256)
    result = replay_carmen(log, cfg, out)

    tum = (out / "trajectory.tum").read_text().splitlines()
    assert [line.split()[0] for line in tum] == stamps
    first = [float(v) for v in tum[0].split()[1:]]
    assert first == pytest.approx([0, 0, 0, 0, 0, 0, 1])
    last = [float(v) for v in tum[-1].split()]
    yaw = 2 * math.atan2(last[6], last[7])
    assert yaw == pytest.approx(0.48, abs=math.radians(1.0))

    grid = result.grid
    assert "image: map.pgm" in (out / "map.yaml").read_text()
    saved = load_map(out / "map.yaml")  # map_server's reading of the files
    assert saved.resolution_m == grid.resolution_m == 0.05
    assert (saved.origin.x, saved.origin.y, saved.origin.yaw) == (-6.4, -6.4, 0.0)
    cells = grid.cells
    # map_saver's trinary classes come back: occupied 100, free 0, unknown -1.
    assert (saved.cells[cells >= 65] == 100).all() and (cells >= 65).any()
    assert (saved.cells[(cells >= 0) & (cells <= 25)] == 0).all()
    assert (saved.cells[cells == -1] == -1).all()
    assert (out / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*"))  # no temporary files left behind


def test_tum_written_and_read_back_keeps_stamps_to_the_microsecond_and_yaw(tmp_path):
    stamps = np.array([1_134_864_629_895_182_000, 976_052_857_337_530_000])
    xyyaw = np.array([[1.5, -2.25, 3.0], [0.0, 4.0, -1.2]])
    write_tum(tmp_path / "t.tum", Trajectory(stamps, xyyaw))
    back_stamps, back = read_tum(tmp_path / "t.tum")
    assert back_stamps.tolist() == sorted(stamps.tolist())
    np.testing.assert_allclose(back, xyyaw[::-1], atol=1e-6)


def test_the_config_is_honoured_for_a_carmen_log(tmp_path):
    """``--config`` reaches a CARMEN replay as it does a bag's: the map comes
    out at the config's resolution, not the default 5 cm."""
    log = tmp_path / "room.clf"
    _write_log(log, 10)
    config = tmp_path / "slam.toml"
    config.write_text(
        "[slam]\nlaser_min_dist = 0.1\nlaser_max_dist = 8.0\n"
        "map_size = 128\nmap_resolution = 0.1\n"
    )
    out = tmp_path / "out"
    assert main(["slam", "replay", str(log), "--out", str(out)]) == 0
    assert load_map(out / "map.yaml").resolution_m == 0.05
    argv = ["slam", "replay", str(log), "--out", str(out), "--config", str(config)]
    assert main(argv) == 0
    assert load_map(out / "map.yaml").resolution_m == 0.1
    assert (out / "trajectory_laser.tum").exists()


def test_bench_slam_finds_every_log_of_a_datasets_folder(tmp_path):
    """One folder per log, its relations beside a bag or a CARMEN log;
    folders without both are not logs."""
    for name, log in (("a-lab", "a-lab.clf"), ("b", "b.clf.orig.bag")):
        (tmp_path / name).mkdir()
        (tmp_path / name / log).write_text("")
        (tmp_path / name / f"{name}.relations").write_text("")
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "c.relations").write_text("")  # no log beside it
    logs = find_logs(tmp_path)
    assert [(log.name, log.path.name) for log in logs] == [
        ("a_lab", "a-lab.clf"),
        ("b", "b.clf.orig.bag"),
    ]
