"""The real base_driver process on a pty to a firmware of protocol version 2.

The "firmware" is a thread writing crafted version-2 telemetry at 50 Hz (real
packets from the codec, byte 0 set to 2, CRC recomputed); the driver must say
so in ``status/base_driver`` and ``base/state`` and send it nothing but HELLOs.
"""

from __future__ import annotations

import os
import queue
import threading
import time
import tty

import msgspec
import pytest

from mecanav.runtime import Node
from schemas import Diagnostics, Twist, TwistStamped, Vector3, WheelState
from services.base_driver.core.protocol import Hello
from services.base_driver.core.stream import StreamDecoder
from tests.base_driver.test_base_driver_version import TELEMETRY, as_version
from tests.conftest import loopback

pytestmark = pytest.mark.slow


class Version2Firmware(threading.Thread):
    def __init__(self) -> None:
        super().__init__(daemon=True)
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        self.received = bytearray()
        self.stop = threading.Event()

    def run(self) -> None:
        seq = 0
        while not self.stop.wait(0.02):
            frame = as_version(msgspec.structs.replace(TELEMETRY, seq=seq), 2)
            os.write(self.master, frame)
            seq += 1
            try:
                self.received += os.read(self.master, 4096)
            except BlockingIOError:
                pass

    def close(self) -> None:
        self.stop.set()
        self.join(timeout=2)
        os.close(self.master)
        os.close(self.slave)


@pytest.mark.timeout(60)
def test_driver_refuses_a_version_2_firmware_and_says_why(tmp_path, port, spawn):
    fw = Version2Firmware()
    fw.start()
    config = tmp_path / "robot.toml"
    config.write_text(
        f'[zenoh]\nmode = "peer"\nconnect = ["tcp/127.0.0.1:{port}"]\n'
        "multicast_scouting = false\n"
        f'[base_driver.serial]\nport = "{os.ttyname(fw.slave)}"\n'
        "[base_driver]\nstatus_period_s = 0.2\n"
    )
    try:
        with Node("test", loopback(listen_port=port)) as node:
            status: queue.Queue[Diagnostics] = queue.Queue()
            state: queue.Queue[WheelState] = queue.Queue()
            node.subscribe(node.keys.status("base_driver"), status.put)
            node.subscribe(node.keys.base_state, state.put)
            cmd = node.publisher(node.keys.cmd_vel)
            child = spawn(
                "-m", "mecanav", "run", "base_driver", "--config", str(config)
            )
            deadline = time.monotonic() + 30
            last_status = last_state = None
            while time.monotonic() < deadline:
                cmd.put(TwistStamped(twist=Twist(linear=Vector3(x=0.3))))
                time.sleep(0.05)  # paced: cmd_vel at 20 Hz, polled as often
                assert child.poll() is None, child.stderr.read()
                while not status.empty():
                    last_status = status.get_nowait()
                while not state.empty():
                    last_state = state.get_nowait()
                if (
                    last_status is not None
                    and last_status.level == "error"
                    and last_state is not None
                    and last_state.firmware_version.startswith("incompatible")
                ):
                    break
            else:
                pytest.fail(f"no refusal reported: {last_status}, {last_state}")
            assert "protocol version 2" in last_status.message
            assert last_state.firmware_version == (
                "incompatible: protocol 2 (base_driver speaks 1)"
            )
            assert last_state.link == "handshaking"
            assert last_state.stats.bad_frames > 0
    finally:
        fw.close()
    sent = StreamDecoder().feed(bytes(fw.received))
    assert sent and {type(m) for m in sent} == {Hello}
