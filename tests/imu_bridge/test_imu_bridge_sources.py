"""Sources over real loopback transports, through the bridge into base_link Imus.

The servers speak the apps' formats of ``docs/devices.md``: a WebSocket server like
Sensor Server's, a UDP / TCP sender like HyperIMU's, an HTTP server like
phyphox's remote access. The phone is mounted flat (screen up, top forward).
"""

from __future__ import annotations

import asyncio
import json
import math
import socket
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import unquote

import numpy as np
import pytest
from websockets.asyncio.server import serve

from services.imu_bridge.core import Mounting, PhoneBridge, SensorKind
from services.imu_bridge.core.phyphox import Buffers
from services.imu_bridge.sources import (
    HyperImuTcpSource,
    HyperImuUdpSource,
    PhyphoxSource,
    SensorServerSource,
)

ACC, GYR, ROT = (
    SensorKind.ACCELEROMETER,
    SensorKind.GYROSCOPE,
    SensorKind.ROTATION_VECTOR,
)
TIMEOUT_S = 5.0


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def take(source, count: int) -> list:
    batches = []
    async for batch in source.batches():
        batches.append(batch)
        if len(batches) == count:
            break
    return batches


def assert_flat_mounting_imu(imu) -> None:
    """Phone reads accel (0, 1, 9.8), gyro (0.1, 0, 0.3), rotation identity."""
    np.testing.assert_allclose(imu.linear_acceleration, [1.0, 0.0, 9.8])
    np.testing.assert_allclose(imu.angular_velocity, [0.0, -0.1, 0.3])
    s = math.sqrt(0.5)
    np.testing.assert_allclose(imu.orientation_xyzw, [0.0, 0.0, s, s], atol=1e-12)


SENSOR_SERVER_MESSAGES = [
    {"type": "android.sensor.accelerometer", "values": [0.0, 1.0, 9.8]},
    {"type": "android.sensor.rotation_vector", "values": [0.0, 0.0, 0.0, 1.0, 0.0]},
    {"type": "android.sensor.gyroscope", "values": [0.1, 0.0, 0.3]},
]


def test_sensor_server_websocket_gives_base_link_imus_and_survives_a_drop() -> None:
    paths = []

    async def phone(ws) -> None:
        paths.append(ws.request.path)
        for k, message in enumerate(SENSOR_SERVER_MESSAGES):
            await ws.send(
                json.dumps({**message, "timestamp": 1_000 + k, "accuracy": 3})
            )
        await ws.send("garbage")
        # Sensor Server closes when the app is paused; the bridge must reconnect.

    async def main():
        async with serve(phone, "127.0.0.1", 0) as server:
            port = server.sockets[0].getsockname()[1]
            source = SensorServerSource(
                "127.0.0.1",
                port,
                [ACC, GYR, ROT],
                now_ns=time.monotonic_ns,
                reconnect_period_s=0.05,
            )
            batches = await asyncio.wait_for(take(source, 6), TIMEOUT_S)
            return source, batches

    source, batches = asyncio.run(main())
    assert unquote(paths[0]) == (
        "/sensors/connect?types="
        + json.dumps(
            [
                "android.sensor.accelerometer",
                "android.sensor.gyroscope",
                "android.sensor.rotation_vector",
            ],
            separators=(",", ":"),
        )
    )
    assert source.stats.connects == 2
    assert source.stats.bad_messages >= 1
    bridge = PhoneBridge(Mounting.preset("flat"))
    imus = [imu for batch in batches for imu in bridge.push(batch)]
    assert len(imus) == 2
    assert_flat_mounting_imu(imus[0])


HYPERIMU_LINE = "1700000000000,0.0,1.0,9.8,0.1,0.0,0.3,0.0,0.0,0.0"
ORDER = ("accelerometer", "gyroscope", "rotation_vector")


def test_hyperimu_udp_datagrams_give_base_link_imus() -> None:
    port = free_port(socket.SOCK_DGRAM)

    async def main():
        source = HyperImuUdpSource("127.0.0.1", port, ORDER, now_ns=time.monotonic_ns)
        sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

        async def phone() -> None:
            k = 0
            while True:  # UDP has no handshake: send until the bridge listens
                line = HYPERIMU_LINE.replace("1700000000000", str(1700000000000 + k))
                sender.sendto(b"x,y\r\n" + line.encode() + b"\r\n", ("127.0.0.1", port))
                k += 10
                await asyncio.sleep(0.01)

        task = asyncio.create_task(phone())
        try:
            batches = await asyncio.wait_for(take(source, 3), TIMEOUT_S)
        finally:
            task.cancel()
            sender.close()
        return source, batches

    source, batches = asyncio.run(main())
    assert source.stats.bad_messages >= 3  # the "x,y" line before each sample
    bridge = PhoneBridge(Mounting.preset("flat"))
    imus = [imu for batch in batches for imu in bridge.push(batch)]
    assert len(imus) == 3
    assert_flat_mounting_imu(imus[-1])


def test_hyperimu_tcp_lines_split_across_writes_and_a_reconnect() -> None:
    port = free_port()

    async def phone() -> None:
        for _ in range(2):
            for _ in range(100):
                try:
                    reader, writer = await asyncio.open_connection("127.0.0.1", port)
                    break
                except OSError:
                    await asyncio.sleep(0.02)
            data = (HYPERIMU_LINE + "#") * 2
            writer.write(data[:17].encode())
            await writer.drain()
            await asyncio.sleep(0.02)
            writer.write(data[17:].encode())
            await writer.drain()
            writer.close()
            await writer.wait_closed()

    async def main():
        source = HyperImuTcpSource("127.0.0.1", port, ORDER, now_ns=time.monotonic_ns)
        task = asyncio.create_task(phone())
        batches = await asyncio.wait_for(take(source, 4), TIMEOUT_S)
        await task
        return source, batches

    source, batches = asyncio.run(main())
    assert source.stats.connects == 2
    assert [len(b) for b in batches] == [3, 3, 3, 3]
    (imu,) = PhoneBridge(Mounting.preset("flat")).push(batches[0])
    assert_flat_mounting_imu(imu)


class _Phyphox(BaseHTTPRequestHandler):
    """phyphox remote access: 10 new accelerometer values per request."""

    queries: list[str] = []
    served = 0

    def do_GET(self) -> None:  # noqa: N802 (http.server's name)
        type(self).queries.append(self.path)
        if self.path.startswith("/control"):
            body = b'{"result" = true}'
        else:
            n0 = type(self).served
            type(self).served += 10
            t = [0.01 * (n0 + i) for i in range(10)]
            buffers = {
                "accX": [0.0] * 10,
                "accY": [1.0] * 10,
                "accZ": [9.8] * 10,
                "acc_time": t,
            }
            body = json.dumps(
                {
                    "buffer": {
                        k: {"size": 0, "updateMode": "partial", "buffer": v}
                        for k, v in buffers.items()
                    },
                    "status": {"measuring": True},
                }
            ).encode()
        self.send_response(200)
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args) -> None:
        pass


def test_phyphox_polling_starts_the_measurement_and_reads_incrementally() -> None:
    server = ThreadingHTTPServer(("127.0.0.1", 0), _Phyphox)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        source = PhyphoxSource(
            "127.0.0.1",
            server.server_address[1],
            {ACC: Buffers(x="accX", y="accY", z="accZ", time="acc_time")},
            now_ns=time.monotonic_ns,
            period_s=0.01,
        )
        batches = asyncio.run(asyncio.wait_for(take(source, 2), TIMEOUT_S))
    finally:
        server.shutdown()
        server.server_close()
    queries = _Phyphox.queries
    assert queries[0] == "/control?cmd=start"
    assert queries[1] == "/get?accX&accY&accZ&acc_time"
    assert queries[2].endswith("acc_time=0.09")
    times = [s.phone_ns for batch in batches for s in batch]
    assert times == sorted(set(times))
    assert len(times) == 20
    np.testing.assert_allclose(
        Mounting.preset("flat").vector(batches[1][0].xyz), [1.0, 0.0, 9.8]
    )


@pytest.mark.parametrize("kind", ["sensorserver", "phyphox"])
def test_unreachable_phone_is_retried_not_raised(kind: str) -> None:
    port = free_port()
    if kind == "sensorserver":
        source = SensorServerSource(
            "127.0.0.1", port, [GYR], now_ns=time.monotonic_ns, reconnect_period_s=0.01
        )
    else:
        source = PhyphoxSource(
            "127.0.0.1",
            port,
            {GYR: Buffers(x="gyrX", y="gyrY", z="gyrZ", time="gyr_time")},
            now_ns=time.monotonic_ns,
            reconnect_period_s=0.01,
        )

    async def main() -> None:
        with pytest.raises(TimeoutError):
            await asyncio.wait_for(take(source, 1), 0.3)

    asyncio.run(main())
    assert source.stats.connects == 0
    assert "Connect" in source.stats.last_error or "refused" in source.stats.last_error
