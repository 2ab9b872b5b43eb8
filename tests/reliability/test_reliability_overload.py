"""Floods on ``scan`` and ``cmd_vel`` do not starve the control loops.

sim + base_driver + imu_bridge + fusion as the Stack's children, the planner
as the test's, at half real time. While the planner drives a mission the
test floods ``scan`` at 70 Hz of wall time (10× the Delta-2A; 20× per
simulated second) with a 100 000-beam scan (800 kB) every 0.5 s; then, with
the robot idle, it floods ``cmd_vel`` at 200 Hz (10× the planner) with
64 kB frame ids. The planner must keep its 20 Hz cycle and base_driver its
odometry rate, the resident memory of both must stay bounded, and the
runtime's inbox drops must be counted where the operator can see them.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from harness.sim_config import run_config
from harness.stack import Part, Stack
from schemas import LaserScan, Twist, TwistStamped
from tests.conftest import free_port
from tests.reliability.helpers import (
    LAB_WORLD,
    MapToOdom,
    Topics,
    end,
    navigate,
    pid_of,
    publish_lab_map,
    rss_kib,
    service,
    sleep_sim,
    wait_for,
)

# Half real time: on a machine shared by many stacks, a starved driver
# process lags less in simulated time (the timings asserted are simulated).
SPEED = 0.5

pytestmark = [
    pytest.mark.slow,
    pytest.mark.timeout(180),
    pytest.mark.needs_firmware,
]

FLOOD_S = 4.0


class Flood(threading.Thread):
    """Publishes ``make(i)`` on ``topic`` at ``rate_hz`` (wall clock) until closed."""

    def __init__(self, node, topic, rate_hz: float, make) -> None:
        super().__init__(daemon=True)
        self.publisher = node.publisher(topic)
        self.period_s = 1.0 / rate_hz
        self.make = make
        self.sent = 0
        self.stop_event = threading.Event()

    def run(self) -> None:
        next_s = time.monotonic()
        while not self.stop_event.is_set():
            self.publisher.put(self.make(self.sent))
            self.sent += 1
            next_s += self.period_s
            self.stop_event.wait(max(0.0, next_s - time.monotonic()))

    def close(self) -> None:
        self.stop_event.set()
        self.join(timeout=5)


def _scan(beams: int) -> LaserScan:
    # Nothing in range: the costmaps only clear, the robot's way stays free.
    return LaserScan.from_arrays(
        np.full(beams, np.inf, np.float32),
        frame_id="laser",
        angle_min=-np.pi,
        angle_increment=2 * np.pi / beams,
        range_min=0.13,
        range_max=8.0,
    )


def _rate_hz(stamps_ns: list[int], start_ns: int, end_ns: int) -> float:
    inside = [t for t in stamps_ns if start_ns <= t < end_ns]
    return len(inside) / ((end_ns - start_ns) / 1e9)


def _largest_gap_s(stamps_ns: list[int], start_ns: int, end_ns: int) -> float:
    inside = sorted(t for t in stamps_ns if start_ns <= t < end_ns)
    return max(np.diff(inside), default=end_ns - start_ns) / 1e9


def test_floods_on_scan_and_cmd_vel_do_not_starve_the_control_loops(tmp_path):
    world = tmp_path / "world.toml"
    world.write_text(LAB_WORLD)
    config = run_config(tmp_path, free_port(), world=str(world), speed=SPEED)
    parts = [Part(s) for s in ("sim", "base_driver", "imu_bridge", "fusion")]
    with Stack(
        parts, log_dir=tmp_path, config=config, sim_time=True, own_router=True
    ) as stack:
        node = stack.node
        rec = Topics(
            node,
            truth=node.keys.sim_truth,
            odom=node.keys.odom,
            wheel=node.keys.odom_wheel,
            state=node.keys.base_state,
            cmd=node.keys.cmd_vel,
            result=node.keys.nav_result,
            planner_status=node.keys.status("planner"),
            base_status=node.keys.status("base_driver"),
        )
        publish_lab_map(node)
        wait_for(
            "fused odometry and the base connected",
            lambda: (
                rec.latest("odom")
                and (s := rec.latest("state")) is not None
                and s.link == "connected"
            ),
            stack,
        )
        sleep_sim(node, 0.5)
        localizer = MapToOdom.from_rest(node, rec.latest("truth"), rec.latest("odom"))
        localizer.start()
        planner = service(stack, "planner", tmp_path)
        floods: list[Flood] = []
        try:
            wait_for("the planner up", lambda: "planner" in str(node.alive()), stack)
            pids = {name: pid_of(stack, name) for name in ("base_driver", "planner")}
            goal_id = navigate(node, stack, (6.0, 1.0, 0.0))
            wait_for("the planner drives", lambda: rec.count("cmd") > 10, stack)
            sleep_sim(node, 1.0)
            rss_before = {name: rss_kib(pid) for name, pid in pids.items()}
            # -- scan flood while the planner drives ---------------------------
            small, huge = _scan(368), _scan(100_000)
            floods.append(Flood(node, node.keys.scan, 70.0, lambda i: small))
            floods.append(Flood(node, node.keys.scan, 2.0, lambda i: huge))
            for flood in floods:
                flood.start()
            start_ns = node.clock.now_ns()
            sleep_sim(node, FLOOD_S)
            end_ns = node.clock.now_ns()
            for flood in floods:
                flood.close()
            planner_cmds = [
                c.stamp_ns for _, c in rec.all("cmd") if c.frame_id != "flood"
            ]
            planner_hz = _rate_hz(planner_cmds, start_ns, end_ns)
            planner_gap_s = _largest_gap_s(planner_cmds, start_ns, end_ns)
            scans_sent = sum(f.sent for f in floods)
            result = wait_for(
                "the mission ends",
                lambda: next(
                    (r for _, r in rec.all("result") if r.goal_id == goal_id), None
                ),
                stack,
                timeout_s=60,
            )
            # -- cmd_vel flood on the idle robot -------------------------------
            sleep_sim(node, 1.0)
            wheel = lambda: [m.stamp_ns for _, m in rec.all("wheel")]  # noqa: E731
            base_start_ns = node.clock.now_ns()
            sleep_sim(node, 2.0)
            baseline_hz = _rate_hz(wheel(), base_start_ns, node.clock.now_ns())
            fat = TwistStamped(twist=Twist(), frame_id="flood" + "x" * 65_536)
            cmd_flood = Flood(node, node.keys.cmd_vel, 200.0, lambda i: fat)
            floods.append(cmd_flood)
            cmd_flood.start()
            start2_ns = node.clock.now_ns()
            sleep_sim(node, FLOOD_S)
            end2_ns = node.clock.now_ns()
            cmd_flood.close()
            flooded_hz = _rate_hz(wheel(), start2_ns, end2_ns)
            wheel_gap_s = _largest_gap_s(wheel(), start2_ns, end2_ns)
            sleep_sim(node, 2.5)  # and a status/base_driver after the flood
            rss_after = {name: rss_kib(pid) for name, pid in pids.items()}
            stack.check()
            assert planner.poll() is None
            print(
                f"\nscan flood: {scans_sent} scans in {FLOOD_S} s; planner cmd_vel "
                f"{planner_hz:.1f} Hz, largest gap {planner_gap_s:.3f} s; mission "
                f"{result.state}\ncmd_vel flood: {cmd_flood.sent} commands; "
                f"odom/wheel {baseline_hz:.1f} Hz before, {flooded_hz:.1f} Hz during, "
                f"largest gap {wheel_gap_s:.3f} s\nRSS before/after (MiB): "
                + ", ".join(
                    f"{n} {rss_before[n] / 1024:.1f} -> {rss_after[n] / 1024:.1f}"
                    for n in pids
                )
            )
            for name in ("planner_status", "base_status"):
                values = rec.latest(name).values
                print(name, {k: v for k, v in values.items() if "dropped" in k})
                assert "dropped_inbox" in values and "dropped_malformed" in values
            assert planner_hz > 0.8 * 20.0, planner_hz
            assert planner_gap_s < 0.25, planner_gap_s  # base_driver's timeout
            assert result.state == "succeeded", result
            assert flooded_hz > 0.9 * baseline_hz, (flooded_hz, baseline_hz)
            for name in pids:
                assert rss_after[name] - rss_before[name] < 64 * 1024, name
        finally:
            for flood in floods:
                flood.close()
            localizer.close()
            end(planner)
