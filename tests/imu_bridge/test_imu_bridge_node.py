"""The imu_bridge service as a process: a phone on loopback → Imus in base_link.

The phone stands upright (portrait, screen facing backwards) on a robot facing
north: it reads gravity on its +y, and its axes are the world's turned +90°
about east. In base_link that is gravity on +z and a heading of +90°.
"""

from __future__ import annotations

import asyncio
import json
import math
import queue
import socket
import threading
import time

import pytest
from websockets.asyncio.server import serve

from mecanav.runtime import Node
from schemas import Diagnostics, Imu, Vector3
from tests.conftest import free_port, loopback

pytestmark = pytest.mark.slow

S = math.sqrt(0.5)
# The phone's readings: accel (0, 9.8, 0), gyro (0.1, 0.2, 0.3), rotation +90° about x.
ACCEL, GYRO, ROTATION = [0.0, 9.8, 0.0], [0.1, 0.2, 0.3], [S, 0.0, 0.0, S, 0.0]


def assert_upright_phone_in_base_link(imu: Imu) -> None:
    assert imu.frame_id == "base_link"
    a, w, q = imu.linear_acceleration, imu.angular_velocity, imu.orientation
    assert (a.x, a.y, a.z) == pytest.approx((0.0, 0.0, 9.8))
    # x → −y, y → +z, z → −x.
    assert (w.x, w.y, w.z) == pytest.approx((-0.3, -0.1, 0.2))
    assert (q.x, q.y, q.z, q.w) == pytest.approx((0.0, 0.0, S, S), abs=1e-9)
    assert imu.angular_velocity_covariance[0] == pytest.approx(0.0025)
    assert imu.linear_acceleration_covariance[8] == pytest.approx(0.01)
    assert imu.orientation_covariance[4] == pytest.approx(0.001)


def run_service(spawn, tmp_path, port: int, section: str):
    config = tmp_path / "robot.toml"
    config.write_text(
        "[imu_bridge]\n" + section + '\n[robot.phone]\npreset = "upright"\n'
    )
    return spawn(
        "-m", "mecanav", "run", "imu_bridge", "--config", str(config),
        "--no-multicast", "--connect", f"tcp/127.0.0.1:{port}",
    )  # fmt: skip


def first_imu(imus: queue.Queue, child) -> Imu:
    try:
        return imus.get(timeout=20)
    except queue.Empty:
        child.kill()
        pytest.fail(f"no Imu; the service said: {child.communicate()[1][-2000:]}")


def test_sensor_server_phone_gives_base_link_imus(tmp_path, port, spawn):
    stop = threading.Event()
    ready: queue.Queue[int] = queue.Queue()

    async def phone(ws) -> None:
        t = 0
        while not stop.is_set():
            for name, values in (
                ("accelerometer", ACCEL),
                ("rotation_vector", ROTATION),
                ("gyroscope", GYRO),
            ):
                message = {"type": f"android.sensor.{name}", "values": values}
                await ws.send(json.dumps({**message, "timestamp": t, "accuracy": 3}))
            t += 20_000_000
            await asyncio.sleep(0.02)

    async def server() -> None:
        async with serve(phone, "127.0.0.1", 0) as srv:
            ready.put(srv.sockets[0].getsockname()[1])
            while not stop.is_set():
                await asyncio.sleep(0.05)

    thread = threading.Thread(target=asyncio.run, args=(server(),), daemon=True)
    thread.start()
    ws_port = ready.get(timeout=5)
    imus: queue.Queue[Imu] = queue.Queue()
    statuses: queue.Queue[Diagnostics] = queue.Queue()
    try:
        with Node("test", loopback(listen_port=port)) as node:
            node.subscribe(node.keys.imu_phone, imus.put)
            node.subscribe(node.keys.status("imu_bridge"), statuses.put)
            child = run_service(
                spawn,
                tmp_path,
                port,
                f'source = "sensorserver"\nstatus_period_s = 0.2\n'
                f'[imu_bridge.sensorserver]\nhost = "127.0.0.1"\nport = {ws_port}\n',
            )
            assert_upright_phone_in_base_link(first_imu(imus, child))
            second = imus.get(timeout=5)
            assert second.stamp_ns >= 0
            while (status := statuses.get(timeout=10)).level != "ok":
                pass
            assert status.values["connects"] == 1
            # The phone's clock starts at 0: the offset is the robot's Unix time.
            assert status.values["clock_offset_s"] == pytest.approx(time.time(), abs=30)
    finally:
        stop.set()
        thread.join(5)


def test_hyperimu_udp_phone_gives_base_link_imus(tmp_path, port, spawn):
    udp_port = free_port()
    imus: queue.Queue[Imu] = queue.Queue()
    with Node("test", loopback(listen_port=port)) as node:
        node.subscribe(node.keys.imu_phone, imus.put)
        child = run_service(
            spawn,
            tmp_path,
            port,
            f'source = "hyperimu"\n[imu_bridge.hyperimu]\nbind_host = "127.0.0.1"\n'
            f"port = {udp_port}\n",
        )
        sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            # HyperIMU's rotation vector carries 3 values; w follows from the norm.
            values = [*ACCEL, *GYRO, *ROTATION[:3]]
            deadline = time.monotonic() + 20
            while imus.empty() and time.monotonic() < deadline:
                stamp_ms = time.time_ns() // 1_000_000
                line = ",".join(str(v) for v in [stamp_ms, *values]) + "\r\n"
                sender.sendto(line.encode(), ("127.0.0.1", udp_port))
                time.sleep(0.02)  # paced: a phone streams at 50 Hz
        finally:
            sender.close()
        assert_upright_phone_in_base_link(first_imu(imus, child))


def test_mpu_source_relays_imu_mpu_rotated_into_base_link(tmp_path, port, spawn):
    """The MPU mounted yawed +90°: its x is base_link's y."""
    config = tmp_path / "robot.toml"
    config.write_text(
        '[imu_bridge]\nsource = "mpu"\n[robot.imu]\nyaw = 1.5707963267948966\n'
    )
    imus: queue.Queue[Imu] = queue.Queue()
    with Node("test", loopback(listen_port=port)) as node:
        node.subscribe(node.keys.imu_phone, imus.put)
        child = spawn(
            "-m", "mecanav", "run", "imu_bridge", "--config", str(config),
            "--no-multicast", "--connect", f"tcp/127.0.0.1:{port}",
        )  # fmt: skip
        deadline = time.monotonic() + 20
        while imus.empty() and time.monotonic() < deadline:
            node.publish(
                node.keys.imu_mpu,
                Imu(
                    stamp_ns=7,
                    frame_id="imu",
                    angular_velocity=Vector3(x=0.5),
                    linear_acceleration=Vector3(z=9.8),
                ),
            )
            node.wait(0.05)
        imu = first_imu(imus, child)
    assert (imu.frame_id, imu.stamp_ns) == ("base_link", 7)
    w, a = imu.angular_velocity, imu.linear_acceleration
    assert (w.x, w.y, w.z) == pytest.approx((0.0, 0.5, 0.0), abs=1e-12)
    assert (a.x, a.y, a.z) == pytest.approx((0.0, 0.0, 9.8), abs=1e-12)
