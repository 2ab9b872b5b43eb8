"""``mecanav slam replay`` on a recording made by ``mecanav record`` over Zenoh."""

from __future__ import annotations

import subprocess
import sys
import threading

import numpy as np
import pytest
from slam_synthetic import cast, room

from mecanav.geometry import Transform
from mecanav.mapfile import load_map
from mecanav.runtime import Node
from mecanav.tools.record import record
from schemas import LaserScan
from services.slam.datasets import read_tum
from tests.conftest import REPO, loopback

pytestmark = pytest.mark.slow

ANGLES = np.linspace(-np.pi, np.pi, 360, endpoint=False)


def publish_drive(node: Node, stop: threading.Event) -> None:
    """40 scans at 10 Hz of a robot driving 2 m along x, with its odometry."""
    node.wait(0.5)
    for i in range(40):
        pose = np.array([0.05 * i, 0.0, 0.0])
        stamp_ns = 1_000_000_000 + i * 100_000_000
        node.publish_transform("odom", "base_link", Transform.planar(*pose), stamp_ns)
        ranges = cast(room(), pose, ANGLES, 8.0).astype(np.float32)
        node.publish(
            node.keys.scan,
            LaserScan.from_arrays(
                ranges,
                stamp_ns=stamp_ns,
                frame_id="laser",
                angle_min=float(ANGLES[0]),
                angle_increment=float(ANGLES[1] - ANGLES[0]),
                range_min=0.1,
                range_max=8.0,
            ),
        )
        if node.wait(0.02) or stop.is_set():
            return


def test_a_recording_replays_into_a_map_and_trajectory(tmp_path, port):
    path = tmp_path / "drive.mcap"
    stop = threading.Event()
    with (
        Node("recorder", loopback(listen_port=port)) as recorder,
        Node("robot", loopback(connect_port=port)) as robot,
    ):
        driver = threading.Thread(target=publish_drive, args=(robot, stop))
        driver.start()
        record(recorder, path, [], duration_s=4.0)
        stop.set()
        driver.join(5)
    config = tmp_path / "robot.toml"
    config.write_text("[robot.laser]\nx = 0.0\nyaw = 0.0\n")
    out = subprocess.run(
        [sys.executable, "-m", "mecanav", "slam", "replay", str(path),
         "--out", str(tmp_path / "out"), "--config", str(config)],
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    stamps_ns, xyyaw = read_tum(tmp_path / "out" / "trajectory.tum")
    assert len(stamps_ns) == 40
    np.testing.assert_allclose(xyyaw[-1], [1.95, 0.0, 0.0], atol=0.03)
    grid = load_map(tmp_path / "out" / "map.yaml")
    assert (grid.cells == 100).sum() > 200
