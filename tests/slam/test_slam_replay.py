"""Offline replay of a CARMEN log: TUM trajectory and ROS map_server files."""

from __future__ import annotations

import math

import numpy as np
import pytest
from slam_synthetic import cast, room

from services.slam.bench import replay, write_tum
from services.slam.config import SlamConfig
from services.slam.core import Trajectory
from services.slam.datasets import read_tum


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
    result = replay(log, out, cfg)

    tum = (out / "trajectory.tum").read_text().splitlines()
    assert [line.split()[0] for line in tum] == stamps
    first = [float(v) for v in tum[0].split()[1:]]
    assert first == pytest.approx([0, 0, 0, 0, 0, 0, 1])
    last = [float(v) for v in tum[-1].split()]
    yaw = 2 * math.atan2(last[6], last[7])
    assert yaw == pytest.approx(0.48, abs=math.radians(1.0))

    yaml = dict(
        line.split(": ", 1) for line in (out / "map.yaml").read_text().splitlines()
    )
    grid = result.grid
    assert yaml["image"] == "map.pgm"
    assert float(yaml["resolution"]) == grid.resolution_m == 0.05
    origin = [float(v) for v in yaml["origin"].strip("[]").split(",")]
    assert origin == [grid.origin_x_m, grid.origin_y_m, 0.0] == [-6.4, -6.4, 0.0]
    assert (yaml["negate"], yaml["occupied_thresh"], yaml["free_thresh"]) == (
        "0",
        "0.65",
        "0.196",
    )

    raw = (out / "map.pgm").read_bytes()
    header = b"P5\n256 256\n255\n"
    assert raw.startswith(header)
    img = np.frombuffer(raw[len(header) :], dtype=np.uint8).reshape(256, 256)[::-1]
    cells = grid.cells
    # map_saver's ternary image: occupied 0, free 254, unknown 205.
    assert (img[cells >= 65] == 0).all() and (cells >= 65).any()
    assert (img[(cells >= 0) & (cells <= 25)] == 254).all()
    assert (img[cells == -1] == 205).all()
    assert (out / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*"))  # no temporary files left behind


def test_tum_written_and_read_back_keeps_stamps_to_the_microsecond_and_yaw(tmp_path):
    stamps = np.array([1_134_864_629_895_182_000, 976_052_857_337_530_000])
    xyyaw = np.array([[1.5, -2.25, 3.0], [0.0, 4.0, -1.2]])
    write_tum(tmp_path / "t.tum", Trajectory(stamps, xyyaw))
    back_stamps, back = read_tum(tmp_path / "t.tum")
    assert back_stamps.tolist() == sorted(stamps.tolist())
    np.testing.assert_allclose(back, xyyaw[::-1], atol=1e-6)
