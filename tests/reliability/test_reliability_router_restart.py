"""The Zenoh router every service is a client of dies and comes back.

sim + base_driver + lidar as clients of a router process (the Stack's, not
its own node), on the wall clock as on the robot; the test's node is the
laptop side, a client too, sending ``cmd_vel``. The router is SIGKILLed while
the robot drives and started again on the same port 3 s later. While it is
down base_driver hears no ``cmd_vel`` and stops the robot; afterwards every
service is back on the network by itself (liveliness, scans, odometry,
``base/state``) and the robot drives again on the laptop's commands.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time

import pytest

from harness.sim_config import run_config
from harness.stack import Part, Stack
from tests.conftest import REPO, free_port, wait_until
from tests.reliability.helpers import (
    LAB_WORLD,
    Commander,
    Topics,
    child_alive,
    end,
    pid_of,
    speed,
    wall_clock_config,
)

pytestmark = [
    pytest.mark.slow,
    pytest.mark.timeout(150),
    pytest.mark.needs_firmware,
]

SERVICES = ("sim", "base_driver", "lidar")
VX = 0.2
DOWN_S = 3.0


def _until(what, ready, stack, services, timeout_s=40.0):
    """Poll ``ready``; fail if a service process died (the router may not
    be the Stack's child any more, so ``stack.check`` cannot be used)."""

    def alive() -> None:
        for name in services:
            assert child_alive(stack, name), f"{name} died\n{stack.logs()}"

    return wait_until(
        what, ready, timeout_s, poll_s=0.05, check=alive, details=stack.logs
    )


def test_services_reconnect_by_themselves_after_a_router_restart(tmp_path):
    world = tmp_path / "world.toml"
    world.write_text(LAB_WORLD)
    config = wall_clock_config(
        run_config(tmp_path, free_port(), world=str(world), speed=1.0)
    )
    with Stack([Part(s) for s in SERVICES], log_dir=tmp_path, config=config) as stack:
        node = stack.node
        rec = Topics(
            node,
            truth=node.keys.sim_truth,
            scan=node.keys.scan,
            wheel=node.keys.odom_wheel,
            state=node.keys.base_state,
        )
        commander = Commander(node, VX)
        commander.start()
        router = None
        try:
            _until(
                "the base connected",
                lambda: (s := rec.latest("state")) and s.link == "connected",
                stack,
                SERVICES,
            )
            commander.on.set()
            _until(
                "the robot drives",
                lambda: (t := rec.latest("truth")) and speed(t) > 0.15,
                stack,
                SERVICES,
            )
            os.kill(pid_of(stack, "router"), signal.SIGKILL)
            before = rec.latest("truth")
            counts = {name: rec.count(name) for name in ("truth", "scan", "state")}
            time.sleep(DOWN_S)  # deliberate: the router stays down for DOWN_S
            commander.on.clear()  # the laptop comes back idle
            router = subprocess.Popen(
                [
                    sys.executable, "-m", "mecanav", "router",
                    "--listen", stack.endpoint, "--no-multicast",
                ],
                cwd=REPO,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )  # fmt: skip
            restarted = time.monotonic()
            for name in ("truth", "scan", "state"):
                _until(
                    f"{name} flowing again after the restart",
                    lambda name=name: rec.count(name) > counts[name] + 5,
                    stack,
                    SERVICES,
                )
            _until(
                "every service's liveliness token back",
                lambda: {node.keys.alive(s) for s in SERVICES} <= set(node.alive()),
                stack,
                SERVICES,
            )
            print(f"\nback {time.monotonic() - restarted:.1f} s after the restart")
            after = next(m for _, m in rec.all("truth") if m.stamp_ns > before.stamp_ns)
            down_s = (after.stamp_ns - before.stamp_ns) / 1e9
            p, q = before.pose.pose.to_2d(), after.pose.pose.to_2d()
            moved_m = math.hypot(q.x - p.x, q.y - p.y)
            print(
                f"link down {down_s:.1f} s of sim time, the robot moved {moved_m:.3f} m"
            )
            # Still driving it would have gone VX * down_s; stopped within
            # 0.5 s of the last command it goes at most VX * 0.5 s.
            assert down_s > 2.0
            assert moved_m < VX * 0.5 + 0.02, moved_m
            assert speed(after) < 0.02
            state = rec.latest("state")
            assert state.link == "connected"
            assert state.targets_mps == (0.0, 0.0, 0.0, 0.0)
            # The laptop commands again: the robot follows.
            commander.on.set()
            _until(
                "the robot drives again",
                lambda: (t := rec.latest("truth")) and speed(t) > 0.15,
                stack,
                SERVICES,
            )
        finally:
            commander.close()
            if router is not None:
                stack.stop()
                end(router)
