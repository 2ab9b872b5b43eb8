"""The lidar service as a process: Delta-2A bytes on a pseudo-terminal → scans on Zenoh.

The port is a symlink to a pty, so unplugging (closing the master) and
plugging in again (a new pty behind the same path) is real to the service.
"""

from __future__ import annotations

import math
import os
import queue
import select
import threading
import tty

import numpy as np
import pytest

from mecanav.runtime import Node
from schemas import Diagnostics, LaserScan
from services.lidar.core import delta2a, rplidar
from tests.conftest import loopback

pytestmark = pytest.mark.slow

SPEED = 6.5


def turn_bytes() -> bytes:
    """One revolution: 2 m everywhere but 1 m within 3° of device angle 90°."""
    frames = []
    for k in range(16):
        angles = 2 * math.pi * k / 16 + np.arange(47) * 2 * math.pi / (16 * 47)
        ranges = np.where(np.abs(angles - math.pi / 2) < math.radians(3), 1.0, 2.0)
        frames.append(
            delta2a.encode_measurement(
                speed_rev_s=SPEED,
                start_angle_rad=2 * math.pi * k / 16,
                ranges_m=ranges,
                qualities=np.full(47, 200),
            )
        )
    return b"".join(frames)


class Lidar:
    """A fake Delta-2A behind a pty: writes turns until unplugged."""

    def __init__(self, link: str) -> None:
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self._slave = slave
        if os.path.lexists(link):
            os.remove(link)
        os.symlink(os.ttyname(slave), link)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        turn = turn_bytes()
        while not self._stop.is_set():
            try:
                os.write(self.master, b"\x01garbage\xaa" + turn)
            except OSError:
                return
            self._stop.wait(1 / SPEED / 4)

    def unplug(self) -> None:
        self._stop.set()
        self._thread.join(5)
        os.close(self.master)
        os.close(self._slave)


def test_pty_bytes_become_laser_scans_and_a_replug_is_survived(tmp_path, port, spawn):
    link = str(tmp_path / "ttyLIDAR")
    config = tmp_path / "robot.toml"
    config.write_text(
        f'[lidar]\nport = "{link}"\nreconnect_period_s = 0.2\n'
        "silence_timeout_s = 0.5\nstatus_period_s = 0.2\n"
    )
    scans: queue.Queue[LaserScan] = queue.Queue()
    statuses: queue.Queue[Diagnostics] = queue.Queue()
    lidar = Lidar(link)
    with Node("test", loopback(listen_port=port)) as node:
        node.subscribe(node.keys.scan, scans.put)
        node.subscribe(node.keys.status("lidar"), statuses.put)
        transforms = node.transforms()
        child = spawn(
            "-m", "mecanav", "run", "lidar", "--config", str(config),
            "--no-multicast", "--connect", f"tcp/127.0.0.1:{port}",
        )  # fmt: skip
        try:
            scan = scans.get(timeout=20)
        except queue.Empty:
            child.kill()
            pytest.fail(f"no scan; the service said: {child.communicate()[1][-2000:]}")
        assert scan.frame_id == "laser"
        ranges = scan.ranges_m
        # Native bins: one beam per sample, 16 frames × 47.
        assert ranges.shape == (16 * 47,)
        assert scan.angle_increment == pytest.approx(2 * math.pi / (16 * 47))
        assert scan.scan_time == pytest.approx(1 / SPEED)
        assert scan.range_min == pytest.approx(0.13) and scan.range_max == 8.0
        # Clockwise device: its 90° is the laser frame's 270°.
        degrees = np.degrees(scan.angles_rad)
        near = np.abs(degrees - 270.0) < 3.0
        np.testing.assert_allclose(ranges[near], 1.0, rtol=1e-6)
        np.testing.assert_allclose(
            ranges[np.abs(degrees - 270.0) > 3.1], 2.0, rtol=1e-6
        )
        assert scan.stamp_ns > 0
        # The mount from [robot.laser]: 0.1 m behind the centre, 0.2 m up, −90°.
        mount = transforms.lookup("base_link", "laser", scan.stamp_ns)
        np.testing.assert_allclose(mount.translation, [-0.1, 0.0, 0.2])
        assert mount.yaw == pytest.approx(-math.pi / 2)

        lidar.unplug()
        lidar = Lidar(link)
        while True:
            status = statuses.get(timeout=20)
            values = status.values
            if values["connects"] == 2 and math.isfinite(values["speed_rev_s"]):
                break
        assert status.level == "ok"
        assert status.values["speed_rev_s"] == pytest.approx(SPEED)
        assert status.values["checksum_failures"] == 0
        assert status.values["bad_bytes"] > 0  # the garbage between turns
        while not scans.empty():
            scans.get_nowait()
        assert scans.get(timeout=10).ranges_m[564] == pytest.approx(1.0)  # 270°
        lidar.unplug()


class Rplidar:
    """A fake RPLIDAR behind a pty: silent until it reads SCAN, then streams."""

    def __init__(self, link: str) -> None:
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self._slave = slave
        os.symlink(os.ttyname(slave), link)
        self.requests = bytearray()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while rplidar.scan() not in self.requests:
            if self._stop.is_set():
                return
            if select.select([self.master], [], [], 0.1)[0]:
                self.requests += os.read(self.master, 64)
        n = 400
        angles = np.linspace(0, 2 * math.pi, n, endpoint=False)
        turn = rplidar.encode_nodes(
            angles, np.full(n, 1.5), np.full(n, 30), angles == 0
        )
        os.write(self.master, bytes.fromhex("A5 5A 05 00 00 40 81"))
        while not self._stop.wait(0.1):  # 10 rev/s
            os.write(self.master, turn)

    def unplug(self) -> None:
        self._stop.set()
        self._thread.join(5)
        os.close(self.master)
        os.close(self._slave)


def test_rplidar_is_started_by_request_and_streams_scans(tmp_path, port, spawn):
    link = str(tmp_path / "ttyRPLIDAR")
    config = tmp_path / "robot.toml"
    config.write_text(f'[lidar]\nmodel = "rplidar"\nport = "{link}"\n')
    device = Rplidar(link)
    scans: queue.Queue[LaserScan] = queue.Queue()
    try:
        with Node("test", loopback(listen_port=port)) as node:
            node.subscribe(node.keys.scan, scans.put)
            child = spawn(
                "-m", "mecanav", "run", "lidar", "--config", str(config),
                "--no-multicast", "--connect", f"tcp/127.0.0.1:{port}",
            )  # fmt: skip
            try:
                scans.get(timeout=20)  # the first may start mid-turn
                scan = scans.get(timeout=5)
            except queue.Empty:
                child.kill()
                pytest.fail(
                    f"no scan; the service said: {child.communicate()[1][-2000:]}"
                )
    finally:
        device.unplug()
    assert device.requests.startswith(rplidar.stop() + rplidar.set_motor_pwm(660))
    np.testing.assert_allclose(scan.ranges_m, 1.5, rtol=1e-6)
    assert scan.range_min == pytest.approx(0.15) and scan.range_max == 12.0
    assert scan.scan_time == pytest.approx(0.1, rel=0.5)  # from host stamps
