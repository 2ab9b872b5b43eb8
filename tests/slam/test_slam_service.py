"""The SLAM service over Zenoh: scans and odometry published by a test node
make a latched map that a late subscriber receives, and the save, serialize,
reset and resume queryables do what they say on the running service."""

from __future__ import annotations

import json
import math
import queue
import subprocess
import sys
import time

import numpy as np
import pytest
from slam_synthetic import cast, room

from harness.stack import Part, Stack
from mecanav.geometry import Transform
from mecanav.mapfile import load_map
from mecanav.runtime import Node, ServiceError
from mecanav.se2 import between
from schemas import (
    LaserScan,
    ResetSlamRequest,
    ResumeSlamRequest,
    SaveMapRequest,
    SerializeSlamRequest,
)
from services.slam.session import decode_session
from tests.conftest import REPO, loopback, wait_matched

pytestmark = [pytest.mark.slow, pytest.mark.timeout(150)]

ANGLES = np.linspace(-math.pi, math.pi, 360, endpoint=False)
SCANS = 30
# A long publishing period: a subscriber that joins between two publications
# gets the map only if the topic is latched.
CONFIG = """\
[robot.laser]
x = 0.0
y = 0.0
yaw = 0.0

[slam]
map_pub_period = 8.0
map_size = 256
laser_min_dist = 0.13
laser_max_dist = 8.0
"""


def _pose(k: int) -> np.ndarray:
    return np.array([-2.0 + 0.05 * k, -1.0 + 0.02 * k, math.radians(2.0 * k)])


def _scan_message(pose: np.ndarray, stamp_ns: int) -> LaserScan:
    return LaserScan.from_arrays(
        cast(room(), pose, ANGLES, 8.0).astype(np.float32),
        stamp_ns=stamp_ns,
        frame_id="laser",
        angle_min=float(ANGLES[0]),
        angle_increment=float(ANGLES[1] - ANGLES[0]),
        range_min=0.13,
        range_max=8.0,
    )


def _drive(node: Node, scans: range, odom_frame: Transform | None = None) -> None:
    """Scans at 10 Hz across the room, each after its odometry (the true pose
    seen from ``odom_frame``, default the map's origin)."""
    odom_frame = odom_frame or Transform.planar(0.0, 0.0, 0.0)
    for k in scans:
        pose = _pose(k)
        stamp_ns = node.clock.now_ns()
        odom = odom_frame.inverse() @ Transform.planar(*pose)
        node.publish_transform("odom", "base_link", odom, stamp_ns)
        time.sleep(0.01)  # paced: the odometry a little ahead, as on the robot
        node.publish(node.keys.scan, _scan_message(pose, stamp_ns))
        time.sleep(0.09)  # paced: 10 Hz


def _get(q: queue.Queue, what: str, stack: Stack, timeout_s: float = 30.0):
    try:
        return q.get(timeout=timeout_s)
    except queue.Empty:
        pytest.fail(f"no {what} within {timeout_s} s\n{stack.logs()}")


def test_slam_service_latches_its_map_and_saves_resets_and_resumes(tmp_path):
    config = tmp_path / "robot.toml"
    config.write_text(CONFIG + f'files_dir = "{tmp_path}"\n')
    with Stack(
        [Part("slam")], log_dir=tmp_path, config=config, own_router=True
    ) as stack:
        node = stack.node
        poses: queue.Queue = queue.Queue()
        early: queue.Queue = queue.Queue()
        node.subscribe(node.keys.slam_pose, poses.put)
        node.subscribe(node.keys.map, early.put)
        # slam subscribes to the scans (after the odometry): they reach it.
        wait_matched(
            node.session,
            node.keys.scan.expr,
            "slam to subscribe to scan",
            30.0,
            check=stack.check,
            details=stack.logs,
        )
        _drive(node, range(SCANS))
        last = None
        for _ in range(SCANS):
            last = _get(poses, "slam/pose for every scan", stack)
        np.testing.assert_allclose(
            last.pose.pose.to_2d().x, 0.05 * (SCANS - 1), atol=0.05
        )
        published = _get(early, "map", stack)
        # Joins after the publication; the next one is 8 s away.
        late: queue.Queue = queue.Queue()
        with Node("late", loopback(connect_port=stack.port)) as late_node:
            late_node.subscribe(late_node.keys.map, late.put)
            got = _get(late, "latched map for the late subscriber", stack, 4.0)
        assert got.stamp_ns == published.stamp_ns
        assert (got.width, got.height) == (published.width, published.height)
        np.testing.assert_array_equal(got.cells_array, published.cells_array)

        saved = node.call(node.keys.save_map, SaveMapRequest(path="room"), 20)
        grid = load_map(saved.yaml_path)
        assert grid.cells.shape == (published.height, published.width)
        assert (grid.cells == 100).sum() > 100 and (grid.cells == 0).sum() > 1000

        session = tmp_path / "room.session"
        answer = node.call(
            node.keys.slam_serialize, SerializeSlamRequest(path="room.session"), 20
        )
        assert answer.scans == SCANS and answer.size_bytes == session.stat().st_size
        assert len(decode_session(session.read_bytes()).state.stamps_ns) == SCANS

        # The same through the command line, as a user would.
        cli = subprocess.run(
            [sys.executable, "-m", "mecanav", "slam", "session", "save",
             "cli.session", "--mode", "client",
             "--connect", stack.endpoint, "--no-multicast"],
            cwd=REPO, capture_output=True, text=True, timeout=60,
        )  # fmt: skip
        assert cli.returncode == 0, cli.stderr
        reply = json.loads(cli.stdout)
        assert reply["path"] == str(tmp_path / "cli.session")
        assert reply["scans"] == SCANS

        # A path that names no file, or one outside files_dir, is refused with
        # the reason, nothing is written, and the map being built is not lost.
        for bad, says in (
            ("", "expected a file path"),
            (".", "expected a file path"),
            ("maps/", "expected a file path"),
            ("a\0b", "expected a file path"),
            ("../../x", "expected a path inside"),
            ("maps/../../x", "expected a path inside"),
            (str(tmp_path.parent / "x"), "expected a path inside"),
        ):
            for key, request in (
                (node.keys.save_map, SaveMapRequest(path=bad)),
                (node.keys.slam_serialize, SerializeSlamRequest(path=bad)),
                (node.keys.slam_resume, ResumeSlamRequest(path=bad)),
            ):
                with pytest.raises(ServiceError, match=f"BadPath.*{says}"):
                    node.call(key, request, 20)
        assert not (tmp_path.parent / "x").exists()
        assert not (tmp_path.parent.parent / "x").exists()
        stack.check()

        reset = node.call(node.keys.slam_reset, ResetSlamRequest(), 20)
        assert reset.scans_dropped == SCANS
        with pytest.raises(ServiceError, match="NoMap"):
            node.call(node.keys.save_map, SaveMapRequest(path="x"), 20)
        # The next scan starts a new map: its pose is the new map frame's origin.
        _drive(node, range(10, 13))
        restart = _get(poses, "slam/pose after the reset", stack).pose.pose.to_2d()
        assert (restart.x, restart.y, restart.yaw) == (0.0, 0.0, 0.0)
        for _ in range(2):
            _get(poses, "slam/pose after the reset", stack)

        cut = tmp_path / "cut.session"
        cut.write_bytes(session.read_bytes()[:-100])
        with pytest.raises(ServiceError, match="BadSession.*truncated"):
            node.call(node.keys.slam_resume, ResumeSlamRequest(path="cut.session"), 20)

        resumed = node.call(
            node.keys.slam_resume, ResumeSlamRequest(path="room.session"), 20
        )
        assert (resumed.scans, resumed.keyframes) == (SCANS, answer.keyframes)
        again = node.call(node.keys.save_map, SaveMapRequest(path="again"), 20)
        np.testing.assert_array_equal(load_map(again.yaml_path).cells, grid.cells)
        # Mapping goes on from the saved pose, with odometry in a new frame
        # (a restarted base): the next scans land where the robot truly is.
        _drive(node, range(SCANS, SCANS + 3), Transform.planar(5.0, -3.0, 1.0))
        for _ in range(3):
            got = _get(poses, "slam/pose after the resume", stack).pose.pose.to_2d()
        rel = between(_pose(0), _pose(SCANS + 2))
        assert math.hypot(got.x - rel[0], got.y - rel[1]) < 0.05
        assert abs(math.remainder(got.yaw - rel[2], math.tau)) < math.radians(1.0)
        stack.check()


def test_a_scan_waits_for_its_own_odometry_and_a_late_one_is_reported(tmp_path):
    """On a busy machine the odometry at a scan's stamp comes after the scan:
    SLAM must map it with that odometry, not the newest one it holds (the
    previous scan's, 0.15 m and 5° away), and say "behind" when scans come
    too late to map."""
    config = tmp_path / "robot.toml"
    # Scans are skipped past 2 s late: a loaded machine's slow first scans
    # are not, the stale one below is.
    config.write_text(
        CONFIG.replace(
            "map_pub_period = 8.0", "map_pub_period = 0.5\nmax_scan_lag_s = 2.0"
        )
    )
    with Stack(
        [Part("slam")], log_dir=tmp_path, config=config, own_router=True
    ) as stack:
        node = stack.node
        corrections: queue.Queue = queue.Queue()
        statuses: queue.Queue = queue.Queue()
        node.subscribe(node.keys.tf("map", "odom"), corrections.put)
        node.subscribe(node.keys.status("slam"), statuses.put)
        # Its first status: slam's loop runs, its subscriptions are declared.
        _get(statuses, "status/slam", stack)
        # The odometry is running: SLAM knows there is odometry to wait for.
        start = Transform.planar(-1.5, -0.5, 0.0)
        node.publish_transform("odom", "base_link", start, node.clock.now_ns())
        for k in range(8):
            pose = np.array([-1.5 + 0.15 * k, -0.5, math.radians(5.0 * k)])
            stamp_ns = node.clock.now_ns()
            node.publish(node.keys.scan, _scan_message(pose, stamp_ns))
            time.sleep(0.15)  # the odometry is late
            for dt_ns in (-5_000_000, 5_000_000):
                node.publish_transform(
                    "odom", "base_link", Transform.planar(*pose), stamp_ns + dt_ns
                )
            time.sleep(0.1)  # paced: a scan every 0.25 s
        # The odometry is exact: map->odom stays what the first scan set.
        first = _get(corrections, "map->odom for each scan", stack).translation
        for _ in range(7):
            t = _get(corrections, "map->odom for each scan", stack).translation
            assert math.hypot(t.x - first.x, t.y - first.y) < 0.03
        stale = node.clock.now_ns() - 5_000_000_000
        node.publish(node.keys.scan, _scan_message(np.zeros(3), stale))
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            status = _get(statuses, "status/slam", stack)
            if status.message.startswith("behind"):
                break
        else:
            pytest.fail(f"status/slam never said behind\n{stack.logs()}")
        assert status.level == "warn" and status.values["skipped"] == 1.0
        # How far the odometry is trusted, said beside: no delay fitted from
        # a robot that has not turned, no step overruled, no loop closed.
        assert status.values["odometry_delay_s"] == 0.0
        assert status.values["odometry_overruled"] == 0.0
        assert status.values["loop_closures"] == status.values["loop_closures_off"] == 0
        stack.check()
