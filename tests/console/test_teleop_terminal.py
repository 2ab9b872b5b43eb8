"""``mecanav teleop`` in a real pseudo-terminal, its cmd_vel received on loopback."""

from __future__ import annotations

import os
import pty
import queue
import threading
import time

import pytest

from mecanav.runtime import Node
from tests.conftest import loopback

pytestmark = pytest.mark.slow


def wait_for(q: queue.Queue, predicate, timeout_s: float = 10.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            message = q.get(timeout=max(0.01, deadline - time.monotonic()))
        except queue.Empty:
            break
        if predicate(message):
            return message
    raise AssertionError("no matching cmd_vel arrived")


def test_keys_typed_in_a_terminal_drive_and_ctrl_c_stops(spawn, port):
    commands: queue.Queue = queue.Queue()
    master, slave = pty.openpty()
    with Node("robot_side", loopback(listen_port=port)) as node:
        node.subscribe(node.keys.cmd_vel, commands.put)
        child = spawn(
            "-m",
            "mecanav",
            "teleop",
            "--no-multicast",
            "--connect",
            f"tcp/127.0.0.1:{port}",
            stdin=slave,
        )
        os.close(slave)
        banner: queue.Queue = queue.Queue()
        threading.Thread(
            target=lambda: [banner.put(line) for line in child.stdout], daemon=True
        ).start()
        wait_for(banner, lambda line: line.startswith("currently:"))

        os.write(master, b"i")
        forward = wait_for(commands, lambda m: m.twist.linear.x > 0)
        assert forward.frame_id == "base_link"
        assert forward.twist.linear.x == pytest.approx(0.5)

        os.write(master, b"J")  # shift: strafe left
        strafe = wait_for(commands, lambda m: m.twist.linear.y > 0)
        assert (strafe.twist.linear.x, strafe.twist.angular.z) == (0.0, 0.0)

        os.write(master, b"q")
        faster = wait_for(commands, lambda m: m.twist.linear.y > 0.5)
        assert faster.twist.linear.y == pytest.approx(0.55)

        os.write(master, b"k")
        wait_for(commands, lambda m: m.twist.linear.y == 0)

        os.write(master, b"o")
        wait_for(commands, lambda m: m.twist.angular.z < 0)
        os.write(master, b"\x03")
        assert child.wait(timeout=10) == 0
        last = wait_for(commands, lambda m: True, timeout_s=2)
        while not commands.empty():
            last = commands.get_nowait()
        assert last.twist.linear.x == 0 and last.twist.angular.z == 0
    os.close(master)
