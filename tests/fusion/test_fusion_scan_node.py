"""Scan odometry in the fusion node, over real Zenoh on loopback.

The base drives through the synthetic room at 0.3 m/s while its wheels,
slipping, claim 0.4 m/s: scans in must give ``odom/laser`` poses of the
true motion out, and the filter's pose must follow the walls.
"""

from __future__ import annotations

import math
import queue

import msgspec
import numpy as np
import pytest
from scan_builders import ROOM, ranges_from
from test_fusion_node import PERIOD_NS, _first, _odom, _pose_request, _serving

from mecanav.config import MecanavConfig
from mecanav.robot import Mount
from mecanav.se2 import compose
from schemas import LaserScan, Odometry
from services.fusion.config import FusionConfig, ScanOdometryConfig
from services.fusion.core import Ekf, PoseMeasurement
from services.fusion.core.scan_odometry import BodyTwist, motion
from services.fusion.scan_input import to_sweep

pytestmark = pytest.mark.flaky(reruns=2)

TRUE_VX = 0.3
WHEEL_VX = 0.4
BEAMS = 360
START_NS = 1_000_000_000


def _scan(stamp_ns: int, base: np.ndarray, laser: Mount) -> LaserScan:
    """An unskewed revolution from the laser of a base at ``base`` (x, y, yaw)."""
    pose = compose(base, np.array([laser.x, laser.y, laser.yaw]))
    ranges = ranges_from(ROOM, lambda k: tuple(pose), BEAMS).astype(np.float32)
    return LaserScan.from_arrays(
        ranges,
        stamp_ns=stamp_ns,
        frame_id="laser",
        angle_increment=2 * math.pi / BEAMS,
        range_min=0.1,
        range_max=8.0,
    )


def _drive(clock, client, config: MecanavConfig, odom: queue.Queue, seconds: float):
    """Wheels every 20 ms, a scan every 0.1 s of the base at TRUE_VX; the
    last odom out."""
    wheel = client.publisher(client.keys.odom_wheel)
    scans = client.publisher(client.keys.scan)
    last = None
    for _ in range(round(seconds * 1e9 / PERIOD_NS)):
        now = clock.now_ns() + PERIOD_NS
        wheel.put(_odom(now, WHEEL_VX))
        if (now - START_NS) % 100_000_000 == 0:
            x = 1.0 + TRUE_VX * (now - START_NS) / 1e9
            scans.put(_scan(now, np.array([x, 1.4, 0.0]), config.robot.laser))
        clock.set(now)
        last = odom.get(timeout=5)
    return last


def _started(clock, client, odom: queue.Queue) -> Odometry:
    """Wheels alone until the filter publishes; its first odom."""
    wheel = client.publisher(client.keys.odom_wheel)

    def step() -> None:
        now = clock.now_ns() + PERIOD_NS
        wheel.put(_odom(now, WHEEL_VX))
        clock.set(now)

    return _first(odom, step)


def _scan_config() -> MecanavConfig:
    return MecanavConfig(
        fusion=FusionConfig(imu=[], scan_odometry=ScanOdometryConfig(enabled=True))
    )


def test_scans_in_give_laser_poses_out_and_the_filter_follows_the_walls(port):
    config = _scan_config()
    with _serving(port, config) as (clock, client):
        odom, laser, status = queue.Queue(), queue.Queue(), queue.Queue()
        client.subscribe(client.keys.odom, odom.put)
        client.subscribe(client.keys.odom_laser, laser.put)
        client.subscribe(client.keys.status("fusion"), status.put)
        client.wait(0.3)
        first = _started(clock, client, odom)
        last = _drive(clock, client, config, odom, 3.0)
        client.wait(0.3)
        poses = []
        while not laser.empty():
            poses.append(laser.get_nowait())
        report = None
        while not status.empty():
            report = status.get_nowait()
    assert len(poses) >= 20
    assert all(p.frame_id == "odom" for p in poses)
    # The laser's steps are the base's true ones: 3 cm a revolution along x.
    x = np.array([p.pose.pose.position.x for p in poses])
    y = np.array([p.pose.pose.position.y for p in poses])
    np.testing.assert_allclose(np.diff(x), TRUE_VX * 0.1, atol=1e-3)
    assert np.ptp(y) < 2e-3
    cov = np.array(poses[-1].pose.covariance).reshape(6, 6)
    assert 0 < cov[0, 0] < 1e-4 and 0 < cov[5, 5] < 1e-4 and cov[2, 2] >= 1e5
    # The filter follows the walls, not the slipping wheels (0.4 m/s).
    travelled_m = last.pose.pose.position.x - first.pose.pose.position.x
    speed = travelled_m / ((last.stamp_ns - first.stamp_ns) / 1e9)
    assert speed == pytest.approx(TRUE_VX, abs=0.02)
    values = report.values
    assert values["laser.applied"] >= 20 and values["laser.outliers"] == 0
    assert values["scan.matched"] >= 20 and values["scan.chain_start"] == 1
    assert not values["laser.timed_out"]


def test_a_set_pose_starts_a_new_chain_there(port):
    """After set_pose to (2, 3, 1 rad) the laser's poses start from there:
    a second later the base is 0.3 m on along its new heading, not pulled
    back to the chain it was on."""
    config = _scan_config()
    with _serving(port, config) as (clock, client):
        odom = queue.Queue()
        client.subscribe(client.keys.odom, odom.put)
        client.wait(0.3)
        _started(clock, client, odom)
        _drive(clock, client, config, odom, 1.0)
        set_at_ns = clock.now_ns()
        reply = client.call(
            client.keys.fusion_set_pose, _pose_request(2.0, 3.0, 1.0), timeout_s=5
        )
        assert reply.ok
        last = _drive(clock, client, config, odom, 1.0)
    moved_s = (last.stamp_ns - set_at_ns) / 1e9
    p = last.pose.pose.position
    assert p.x == pytest.approx(2.0 + TRUE_VX * moved_s * math.cos(1.0), abs=0.02)
    assert p.y == pytest.approx(3.0 + TRUE_VX * moved_s * math.sin(1.0), abs=0.02)


def test_a_clockwise_revolution_is_deskewed_to_its_middle():
    """A clockwise head (negative time increment: beam k measured
    (k · Δt) mod T after the stamp) on a base at 0.4 m/s and 0.8 rad/s:
    de-skewed with that twist, every return lies where the laser would see
    it from the base's pose at the revolution's middle, to < 1 mm; taken as
    measured, centimetres off."""
    laser = Mount(x=-0.1, yaw=-math.pi / 2)
    twist = BodyTwist(vx_m_s=0.4, vy_m_s=0.1, vyaw_rad_s=0.8)
    period_s, stamp_ns = 0.14, 2_000_000_000
    increment = -period_s / BEAMS
    middle = np.array([1.0, 2.2, 0.3])

    def laser_at(k: int) -> tuple[float, float, float]:
        t = (k * increment) % period_s - period_s / 2
        return tuple(
            compose(compose(middle, motion(twist, t)), [laser.x, 0, laser.yaw])
        )

    scan = LaserScan.from_arrays(
        ranges_from(ROOM, laser_at, BEAMS).astype(np.float32),
        stamp_ns=stamp_ns,
        angle_increment=2 * math.pi / BEAMS,
        time_increment=increment,
        scan_time=period_s,
        range_min=0.1,
        range_max=8.0,
    )
    cfg = ScanOdometryConfig()
    sweep = to_sweep(scan, twist, laser, cfg)
    assert sweep.stamp_ns == stamp_ns + 70_000_000 and sweep.period_s == period_s
    assert sweep.points.shape[0] > 300
    assert _farthest_from_walls_m(sweep.points, middle) < 1e-3
    raw = to_sweep(scan, twist, laser, msgspec.structs.replace(cfg, deskew=False))
    assert _farthest_from_walls_m(raw.points, middle) > 0.02


def _farthest_from_walls_m(points: np.ndarray, base: np.ndarray) -> float:
    """The largest distance from a base_link point, put in the room from
    ``base``, to the nearest wall of ROOM."""
    c, s = math.cos(base[2]), math.sin(base[2])
    world = points @ np.array([[c, s], [-s, c]]) + base[:2]
    nearest = np.full(world.shape[0], np.inf)
    for ax, ay, bx, by in ROOM:
        a, ab = np.array([ax, ay]), np.array([bx - ax, by - ay])
        t = np.clip((world - a) @ ab / (ab @ ab), 0.0, 1.0)
        gap = np.linalg.norm(world - (a + t[:, None] * ab), axis=1)
        nearest = np.minimum(nearest, gap)
    return float(nearest.max())


def test_the_scan_odometry_is_an_input_of_its_own_with_its_own_timeout():
    """The operator's pose inputs stay as configured; the scan's is ``laser``
    with a 0.5 s timeout, not the filter's 0.1 s, so a 7 Hz lidar is not
    reported quiet between its revolutions."""
    cfg = FusionConfig(scan_odometry=ScanOdometryConfig(enabled=True))
    assert cfg.pose == []
    assert cfg.scan_odometry.as_pose_input().config[:6] == [
        True, True, False, False, False, True,
    ]  # fmt: skip
    ekf = Ekf(cfg)
    ekf.process(
        PoseMeasurement(
            sensor="laser",
            stamp_ns=1_000_000_000,
            pose=np.zeros(6),
            pose_covariance=np.eye(6) * 1e-4,
        )
    )
    status = {s.sensor: s for s in ekf.sensor_status(1_300_000_000)}
    assert not status["laser"].timed_out and status["odom0"].timed_out
    later = {s.sensor: s for s in ekf.sensor_status(1_600_000_000)}
    assert later["laser"].timed_out
    assert "laser" not in Ekf(FusionConfig()).sensors


def test_scan_odometry_is_off_by_default_and_reads_from_toml():
    assert not FusionConfig().scan_odometry.enabled
    cfg = msgspec.toml.decode(
        b"[scan_odometry]\nenabled = true\nkey = 'scan'\n"
        b"pose_rejection_threshold = 5.0\n[scan_odometry.matcher]\nhuber_m = 0.03\n",
        type=FusionConfig,
    )
    assert cfg.scan_odometry.enabled and cfg.scan_odometry.matcher.huber_m == 0.03
    with pytest.raises(msgspec.ValidationError, match="hubr"):
        msgspec.toml.decode(b"[scan_odometry.matcher]\nhubr = 1\n", type=FusionConfig)
