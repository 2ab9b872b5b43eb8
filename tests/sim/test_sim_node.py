"""The sim node over real Zenoh on loopback: lidar pty, phone UDP, truth, clock."""

from __future__ import annotations

import json
import queue
import socket
import struct
import threading
import time

import pytest
import serial

from mecanav.config import MecanavConfig
from mecanav.runtime import Node
from services.sim.config import PhoneConfig, SimConfig, WireConfig
from services.sim.node import run
from tests.conftest import loopback, wait_until

pytestmark = pytest.mark.needs_firmware


def _wait_for(path, timeout_s: float = 10.0) -> None:
    wait_until(f"{path} to appear", path.is_symlink, timeout_s, poll_s=0.02)


def _read_one_frame(port: serial.Serial) -> bytes:
    """Sync on 0xAA, take L + 2 bytes, accept when the sum checksum holds."""
    buf = b""
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        buf += port.read(256)
        start = buf.find(b"\xaa")
        while start >= 0 and len(buf) - start >= 3:
            length = struct.unpack(">H", buf[start + 1 : start + 3])[0]
            end = start + length + 2
            if len(buf) < end:
                break
            frame = buf[start:end]
            if (sum(frame[:length]) & 0xFFFF) == struct.unpack(">H", frame[-2:])[0]:
                return frame
            start = buf.find(b"\xaa", start + 1)
    raise TimeoutError("no Delta-2A frame with a valid checksum")


@pytest.mark.timeout(60)
def test_node_streams_lidar_phone_truth_and_clock(tmp_path, port):
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    udp.bind(("127.0.0.1", 0))
    udp.settimeout(5.0)
    link = tmp_path / "lidar"
    cfg = SimConfig(
        speed=2.0,
        wire=WireConfig(
            lidar_link=str(link),
            firmware_link=str(tmp_path / "base"),
            phone_port=udp.getsockname()[1],
        ),
    )
    config = MecanavConfig(sim=cfg)
    truth: queue.Queue = queue.Queue()
    clock: queue.Queue = queue.Queue()
    with (
        Node("sim", loopback(listen_port=port)) as sim_node,
        Node("probe", loopback(connect_port=port)) as probe,
    ):
        probe.subscribe(probe.keys.sim_truth, truth.put)
        probe.subscribe(probe.keys.clock, clock.put)
        probe.wait(0.3)
        thread = threading.Thread(target=run, args=(config, sim_node), daemon=True)
        thread.start()
        try:
            _wait_for(link)
            _wait_for(tmp_path / "base")  # the firmware in the loop's pty
            with serial.Serial(str(link), 230400, timeout=0.5) as port_:
                frame = _read_one_frame(port_)
            assert frame[4:6] == b"\x61\xad" and len(frame) == 8 + 5 + 3 * 23 + 2
            line, _ = udp.recvfrom(4096)
            assert line.endswith(b"\r\n") and len(line.decode().split(",")) == 10
            first = truth.get(timeout=5.0)
            assert first.frame_id == "map"
            assert first.pose.pose.to_2d().x == pytest.approx(1.0)  # the lab's start
            stamps = [clock.get(timeout=5.0).stamp_ns for _ in range(3)]
            assert stamps == sorted(stamps) and stamps[0] > 0
        finally:
            sim_node.stop()
            thread.join(5.0)
            udp.close()
    assert not thread.is_alive()
    assert not link.exists() and not (tmp_path / "base").exists()


@pytest.mark.timeout(60)
def test_node_serves_sensor_server_websocket_clients(tmp_path, port):
    from urllib.parse import quote

    pytest.importorskip("websockets")
    from websockets.sync.client import connect

    from tests.conftest import free_port

    ws_port = free_port()
    cfg = SimConfig(
        speed=2.0,
        phone=PhoneConfig(source="sensorserver"),
        wire=WireConfig(
            lidar_link=str(tmp_path / "lidar"),
            firmware_link=str(tmp_path / "base"),
            sensorserver_port=ws_port,
        ),
    )
    with Node("sim", loopback(listen_port=port)) as sim_node:
        thread = threading.Thread(
            target=run, args=(MecanavConfig(sim=cfg), sim_node), daemon=True
        )
        thread.start()
        try:
            _wait_for(tmp_path / "lidar")
            types = '["android.sensor.gyroscope","android.sensor.rotation_vector"]'
            url = f"ws://127.0.0.1:{ws_port}/sensors/connect?types={quote(types)}"
            with connect(url, open_timeout=5) as ws:
                got = [json.loads(ws.recv(timeout=5)) for _ in range(4)]
            assert {m["type"] for m in got} == set(json.loads(types))
            rotation = next(m for m in got if m["type"].endswith("rotation_vector"))
            assert len(rotation["values"]) == 5 and rotation["timestamp"] > 0
            one = f"ws://127.0.0.1:{ws_port}/sensor/connect?type=android.sensor.accelerometer"
            with connect(one, open_timeout=5) as ws:
                single = json.loads(ws.recv(timeout=5))
            assert "type" not in single and single["values"][2] > 9.0
        finally:
            sim_node.stop()
            thread.join(5.0)
    assert not thread.is_alive()
