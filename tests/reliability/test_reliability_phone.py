"""The phone stops streaming: imu_bridge says so, fusion degrades and recovers.

imu_bridge (HyperIMU over UDP) and fusion as real processes on the wall
clock; the test plays the phone (HyperIMU lines at 50 Hz, lying still) and
the base (``odom/wheel`` at 50 Hz, standing still). The phone goes quiet for
3 s: ``status/imu_bridge`` turns stale, ``status/fusion`` warns that the
phone's input timed out, fusion keeps publishing finite odometry whose yaw
variance grows (nothing absolute measures yaw any more); when the phone
streams again both are ok and the yaw variance shrinks back.
"""

from __future__ import annotations

import math
import socket
import threading
import time

import numpy as np
import pytest

from harness.sim_config import run_config
from harness.stack import Part, Stack
from schemas import Odometry, PoseWithCovariance, TwistWithCovariance
from services.sim.core import ImuSample, hyperimu_line
from tests.conftest import free_port
from tests.reliability.helpers import (
    Topics,
    wait_for,
    wall_clock_config,
    without_scan_odometry,
)

pytestmark = [pytest.mark.slow, pytest.mark.timeout(90)]

QUIET_S = 3.0


class Phone(threading.Thread):
    """HyperIMU lines for a phone lying still, 50 Hz, while ``on`` is set."""

    def __init__(self, port: int) -> None:
        super().__init__(daemon=True)
        self.port = port
        self.on = threading.Event()
        self.stop_event = threading.Event()

    def run(self) -> None:
        sample = ImuSample(
            stamp_ns=0,
            orientation=np.array([1.0, 0.0, 0.0, 0.0]),
            gyro_rad_s=np.zeros(3),
            accel_m_s2=np.array([0.0, 0.0, 9.80665]),
        )
        sensors = ("accelerometer", "gyroscope", "rotation_vector")
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as udp:
            while not self.stop_event.wait(0.02):
                if self.on.is_set():
                    line = hyperimu_line(
                        sample, sensors, unix_ms=time.time_ns() // 1_000_000
                    )
                    udp.sendto(line, ("127.0.0.1", self.port))

    def close(self) -> None:
        self.stop_event.set()
        self.join(timeout=2)


class Base(threading.Thread):
    """``odom/wheel`` of a base standing still, 50 Hz."""

    def __init__(self, node) -> None:
        super().__init__(daemon=True)
        self.node = node
        self.stop_event = threading.Event()

    def run(self) -> None:
        cov = tuple(
            float(v) for v in np.diag([1e-4, 1e-4, 1e6, 1e6, 1e6, 1e-3]).ravel()
        )
        twist_cov = tuple(
            float(v) for v in np.diag([1e-4, 1e-4, 1e6, 1e6, 1e6, 1e-4]).ravel()
        )
        publisher = self.node.publisher(self.node.keys.odom_wheel)
        while not self.stop_event.wait(0.02):
            publisher.put(
                Odometry(
                    stamp_ns=self.node.clock.now_ns(),
                    frame_id="odom",
                    pose=PoseWithCovariance(covariance=cov),
                    twist=TwistWithCovariance(covariance=twist_cov),
                )
            )

    def close(self) -> None:
        self.stop_event.set()
        self.join(timeout=2)


def _yaw_var(odom: Odometry) -> float:
    return odom.pose.covariance[35]


def test_a_silent_phone_is_reported_and_fusion_predicts_on_until_it_returns(tmp_path):
    phone_port = free_port()
    config = without_scan_odometry(wall_clock_config(run_config(tmp_path, phone_port)))
    with Stack(
        [Part("imu_bridge"), Part("fusion")],
        log_dir=tmp_path,
        config=config,
        own_router=True,
    ) as stack:
        node = stack.node
        rec = Topics(
            node,
            odom=node.keys.odom,
            bridge=node.keys.status("imu_bridge"),
            fusion=node.keys.status("fusion"),
        )
        phone, base = Phone(phone_port), Base(node)
        phone.on.set()
        phone.start()
        base.start()
        try:
            ok = lambda name: (s := rec.latest(name)) and s.level == "ok"  # noqa: E731
            wait_for(
                "imu_bridge and fusion ok", lambda: ok("bridge") and ok("fusion"), stack
            )
            # Deliberate: the phone streams on for 1 s (50 samples), fusion's
            # yaw variance settles at its streaming level.
            time.sleep(1.0)
            streaming_var = _yaw_var(rec.latest("odom"))
            phone.on.clear()
            quiet_from = node.clock.now_ns()
            bridge = wait_for(
                "imu_bridge reports the phone stale",
                lambda: (s := rec.latest("bridge")) and s.level == "stale" and s,
                stack,
            )
            fusion = wait_for(
                "fusion warns that an input timed out",
                lambda: (s := rec.latest("fusion")) and s.level == "warn" and s,
                stack,
            )
            # Deliberate: the phone stays quiet for QUIET_S in all.
            time.sleep(max(0.0, QUIET_S - (node.clock.now_ns() - quiet_from) / 1e9))
            quiet = [m for t, m in rec.all("odom") if t > quiet_from]
            quiet_var = _yaw_var(quiet[-1])
            print(
                f"\nphone quiet: imu_bridge {bridge.level} ({bridge.message}), "
                f"fusion {fusion.level} ({fusion.message}); {len(quiet)} odom in "
                f"{QUIET_S} s; yaw variance {streaming_var:.2e} -> {quiet_var:.2e}"
            )
            assert len(quiet) > 10 * QUIET_S  # still publishing (predict + wheels)
            for m in quiet:
                p = m.pose.pose
                assert all(
                    math.isfinite(v)
                    for v in (
                        p.position.x,
                        p.position.y,
                        p.orientation.z,
                        *m.pose.covariance,
                    )
                )
            assert quiet_var > streaming_var
            phone.on.set()
            wait_for("both ok again", lambda: ok("bridge") and ok("fusion"), stack)
            back = wait_for(
                "fusion's yaw variance back below its quiet level",
                lambda: (m := rec.latest("odom")) and _yaw_var(m) < quiet_var and m,
                stack,
            )
            back_var = _yaw_var(back)
            print(f"phone back: yaw variance {back_var:.2e}")
            assert back_var < quiet_var
            stack.check()
        finally:
            phone.close()
            base.close()
