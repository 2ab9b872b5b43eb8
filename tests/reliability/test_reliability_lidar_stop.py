"""A lidar that stops spinning: the lidar service reports it and recovers.

The real lidar service on a pty to a fake Delta-2A (the lidar node tests'
turn generator). The head first stops sending measurement frames (motor
stalled, port still open): ``status/lidar`` turns to an error after
``silence_timeout_s`` and no scans come. Then it sends frames that report a
speed of 0 rev/s: still no scans and not ``ok``. When it spins again, scans
and an ``ok`` status come back without restarting the service.
"""

from __future__ import annotations

import math
import os
import queue
import threading
import time
import tty

import numpy as np
import pytest

from mecanav.runtime import Node
from schemas import Diagnostics, LaserScan
from services.lidar.core import delta2a
from tests.conftest import loopback

pytestmark = [pytest.mark.slow, pytest.mark.timeout(90)]

SPEED = 6.5


def _turn(speed_rev_s: float) -> bytes:
    frames = []
    for k in range(16):
        frames.append(
            delta2a.encode_measurement(
                speed_rev_s=speed_rev_s,
                start_angle_rad=2 * math.pi * k / 16,
                ranges_m=np.full(47, 2.0),
                qualities=np.full(47, 200),
            )
        )
    return b"".join(frames)


class Head(threading.Thread):
    """A Delta-2A behind a pty whose motor the test controls."""

    def __init__(self, link: str) -> None:
        super().__init__(daemon=True)
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.symlink(os.ttyname(self._slave), link)
        self.mode = "spinning"  # spinning | silent | stalled
        self.stop_event = threading.Event()

    def run(self) -> None:
        turns = {"spinning": _turn(SPEED), "stalled": _turn(0.0)}
        while not self.stop_event.wait(1 / SPEED):
            data = turns.get(self.mode)
            if data:
                try:
                    os.write(self.master, data)
                except OSError:
                    continue  # nobody reading: the bytes are lost

    def close(self) -> None:
        self.stop_event.set()
        self.join(5)
        os.close(self.master)
        os.close(self._slave)


def _status(statuses: queue.Queue, ok, what: str, timeout_s: float = 15.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            s = statuses.get(timeout=0.5)
        except queue.Empty:
            continue
        if ok(s):
            return s
    pytest.fail(f"status/lidar never showed {what} within {timeout_s} s")


def _drain(q: queue.Queue) -> list:
    """Everything ``q`` holds now."""
    items = []
    while not q.empty():
        items.append(q.get_nowait())
    return items


def test_a_lidar_that_stops_spinning_is_reported_and_recovered(tmp_path, port, spawn):
    link = str(tmp_path / "ttyLIDAR")
    config = tmp_path / "robot.toml"
    config.write_text(
        f'[lidar]\nport = "{link}"\nreconnect_period_s = 0.2\n'
        "silence_timeout_s = 0.5\nstatus_period_s = 0.2\n"
    )
    head = Head(link)
    head.start()
    scans: queue.Queue[LaserScan] = queue.Queue()
    statuses: queue.Queue[Diagnostics] = queue.Queue()
    try:
        with Node("test", loopback(listen_port=port)) as node:
            node.subscribe(node.keys.scan, scans.put)
            node.subscribe(node.keys.status("lidar"), statuses.put)
            child = spawn(
                "-m", "mecanav", "run", "lidar", "--config", str(config),
                "--no-multicast", "--connect", f"tcp/127.0.0.1:{port}",
            )  # fmt: skip
            scans.get(timeout=20)
            _status(statuses, lambda s: s.level == "ok", "ok while spinning")

            head.mode = "silent"
            silent = _status(statuses, lambda s: s.level == "error", "an error")
            _drain(scans)
            time.sleep(1.0)  # deliberate: no scan may come meanwhile
            assert _drain(scans) == []

            head.mode = "stalled"
            # The service reads the stalled head's frames (after reconnecting
            # from the silence, perhaps), and still does a second later.
            stalled = _status(
                statuses, lambda s: "not spinning" in s.message, "not spinning"
            )
            _drain(scans)
            _drain(statuses)
            time.sleep(1.0)  # deliberate: no scan may come meanwhile
            stalled_scans = len(_drain(scans))
            stalled_statuses = _drain(statuses)

            head.mode = "spinning"
            back = _status(
                statuses,
                lambda s: s.level == "ok" and s.values.get("speed_rev_s") == SPEED,
                "ok again",
            )
            scans.get(timeout=10)
            print(
                f"\nsilent: {silent.level} ({silent.message}); stalled: "
                f"{stalled.level} ({stalled.message}), {stalled_scans} scans; "
                f"back: {back.level}, connects {back.values.get('connects')}"
            )
            assert stalled.level != "ok"
            assert stalled_statuses and stalled_statuses[-1].level != "ok"
            assert stalled_scans == 0
            assert child.poll() is None
    finally:
        head.close()
