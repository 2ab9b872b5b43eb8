"""``mecanav slam replay`` on a recording made by ``mecanav record`` over Zenoh."""

from __future__ import annotations

import subprocess
import sys
import threading

import numpy as np
import pytest
from slam_synthetic import cast, room

from mecanav.config import load_config
from mecanav.geometry import Transform
from mecanav.mapfile import load_map
from mecanav.runtime import Node
from mecanav.se2 import wrap_angle
from mecanav.tools.record import record
from schemas import LaserScan
from services.slam.datasets import read_tum
from services.slam.recording import replay_recording
from tests.conftest import REPO, loopback, wait_matched

pytestmark = pytest.mark.slow

ANGLES = np.linspace(-np.pi, np.pi, 360, endpoint=False)


def scan_of(ranges: np.ndarray, stamp_ns: int, **timing: float) -> LaserScan:
    """A 360-beam scan of ``ranges`` (``timing``: its beams' time_increment
    and scan_time, none by default)."""
    return LaserScan.from_arrays(
        ranges,
        stamp_ns=stamp_ns,
        frame_id="laser",
        angle_min=float(ANGLES[0]),
        angle_increment=float(ANGLES[1] - ANGLES[0]),
        range_min=0.1,
        range_max=8.0,
        **timing,
    )


def publish_drive(node: Node, stop: threading.Event) -> None:
    """40 scans at 10 Hz of a robot driving 2 m along x, with its odometry."""
    wait_matched(node.session, node.keys.scan.expr, "the recorder")
    for i in range(40):
        pose = np.array([0.05 * i, 0.0, 0.0])
        stamp_ns = 1_000_000_000 + i * 100_000_000
        node.publish_transform("odom", "base_link", Transform.planar(*pose), stamp_ns)
        ranges = cast(room(), pose, ANGLES, 8.0).astype(np.float32)
        node.publish(node.keys.scan, scan_of(ranges, stamp_ns))
        if node.wait(0.02) or stop.is_set():
            return


def record_of(publish, path, port: int, duration_s: float):
    """``path``: a recording over Zenoh of what ``publish`` sends."""
    stop = threading.Event()
    with (
        Node("recorder", loopback(listen_port=port)) as recorder,
        Node("robot", loopback(connect_port=port)) as robot,
    ):
        driver = threading.Thread(target=publish, args=(robot, stop))
        driver.start()
        record(recorder, path, [], duration_s=duration_s)
        stop.set()
        driver.join(5)
    return path


def test_a_recording_replays_into_a_map_and_trajectory(tmp_path, port):
    path = record_of(publish_drive, tmp_path / "drive.mcap", port, 4.0)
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


SPIN_RAD_S = 1.5
SCAN_S = 0.1


def spin_pose(t_s: float) -> np.ndarray:
    """A robot turning on the spot at ``SPIN_RAD_S`` and creeping along x."""
    return np.array([0.02 * t_s, 0.0, SPIN_RAD_S * t_s])


def publish_spin(node: Node, stop: threading.Event) -> None:
    """30 scans of a spinning robot, each beam cast from the pose at its own
    time (a real spinning lidar's skew: 8.6° across a revolution), with the
    odometry at 50 Hz."""
    wait_matched(node.session, node.keys.scan.expr, "the recorder")
    start_ns = 1_000_000_000
    for i in range(30):
        stamp_ns = start_ns + round(i * SCAN_S * 1e9)
        for k in range(5):
            t_s = i * SCAN_S + k * SCAN_S / 5
            node.publish_transform(
                "odom",
                "base_link",
                Transform.planar(*spin_pose(t_s)),
                start_ns + round(t_s * 1e9),
            )
        beam_t = i * SCAN_S + np.arange(ANGLES.size) * SCAN_S / ANGLES.size
        ranges = np.array(
            [cast(room(), spin_pose(t), ANGLES[b : b + 1], 8.0)[0]
             for b, t in enumerate(beam_t)]
        ).astype(np.float32)  # fmt: skip
        node.publish(
            node.keys.scan,
            scan_of(
                ranges, stamp_ns, time_increment=SCAN_S / ANGLES.size, scan_time=SCAN_S
            ),
        )
        if node.wait(0.02) or stop.is_set():
            return
    # The odometry past the last scan's revolution.
    node.publish_transform(
        "odom", "base_link", Transform.planar(*spin_pose(30 * SCAN_S)),
        start_ns + round(30 * SCAN_S * 1e9),
    )  # fmt: skip


def test_a_recording_is_deskewed_as_the_live_node_deskews(tmp_path, port):
    """A spinning robot's skewed scans: replayed with ``[slam] deskew`` on,
    the poses are the odometry's at each stamp; off, the matcher puts each
    scan near its mid-revolution heading, degrees ahead."""
    path = record_of(publish_spin, tmp_path / "spin.mcap", port, 3.5)
    yaw_errors = {}
    for deskew in (True, False):
        config = tmp_path / f"robot_{deskew}.toml"
        config.write_text(
            "[robot.laser]\nx = 0.0\nyaw = 0.0\n"
            f"[slam]\ndeskew = {str(deskew).lower()}\n"
        )
        result = replay_recording(path, load_config(config))
        traj = result.trajectory
        assert len(traj.stamps_ns) >= 25
        truth = np.array([spin_pose((s - 1_000_000_000) / 1e9) for s in traj.stamps_ns])
        # Relative to the first pose: the map frame is the first scan's pose.
        want = wrap_angle(truth[:, 2] - truth[0, 2])
        yaw_errors[deskew] = np.degrees(np.abs(wrap_angle(traj.xyyaw[:, 2] - want)))
    assert np.median(yaw_errors[True]) < 1.0, yaw_errors[True]
    assert np.median(yaw_errors[False]) > 2.0, yaw_errors[False]
