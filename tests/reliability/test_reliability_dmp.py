"""The MPU6050's DMP fails and comes back: base_driver reports it and keeps
odometry right on the encoders.

The real base_driver process on a pty to the firmware host library (the
``PtyRobot`` of the base_driver node tests: firmware, motors without slip,
an MPU whose DMP packets carry the true heading). ``fw_set_dmp_status(1)``
makes the firmware report a failed DMP: ``base/state`` says ``imu_ok:
false``, ``imu/mpu`` stops, and a turn driven meanwhile is still measured
right (heading from the encoders). With the status back to 0 the MPU is
used again, with no jump in the heading.
"""

from __future__ import annotations

import math
import queue
import time

import pytest

from mecanav.runtime import Node
from schemas import Imu, Odometry, Twist, TwistStamped, Vector3, WheelState
from tests.base_driver.test_base_driver_node import PtyRobot
from tests.conftest import loopback

pytestmark = [
    pytest.mark.slow,
    pytest.mark.timeout(90),
    pytest.mark.needs_firmware,
]


def _latest(q: queue.Queue, timeout_s: float = 2.0):
    item = q.get(timeout=timeout_s)
    while not q.empty():
        item = q.get_nowait()
    return item


def _until(q: queue.Queue, ok, what: str, timeout_s: float = 10.0):
    """The first message of ``q`` that is ``ok``; fails after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while (left_s := deadline - time.monotonic()) > 0:
        try:
            message = q.get(timeout=left_s)
        except queue.Empty:
            break
        if ok(message):
            return message
    pytest.fail(f"no {what} within {timeout_s} s")


def _until_state(state: queue.Queue, ok, what: str, timeout_s: float = 10.0):
    return _until(state, ok, f"base/state showing {what}", timeout_s)


def _turn(node: Node, wz: float, seconds: float) -> None:
    pub = node.publisher(node.keys.cmd_vel)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pub.put(TwistStamped(twist=Twist(angular=Vector3(z=wz))))
        node.wait(0.02)
    for _ in range(30):  # zero for 0.6 s: at rest
        pub.put(TwistStamped(twist=Twist()))
        node.wait(0.02)


def _yaw_error(odom: Odometry, robot: PtyRobot) -> float:
    return abs(math.remainder(odom.pose.pose.to_2d().yaw - robot.truth()[2], math.tau))


def test_a_failed_dmp_is_reported_survived_and_recovered(tmp_path, port, spawn):
    robot = PtyRobot(seed=0, port=tmp_path / "ttyDUE")
    robot.start()
    config = tmp_path / "robot.toml"
    config.write_text(
        f'[zenoh]\nmode = "peer"\nconnect = ["tcp/127.0.0.1:{port}"]\n'
        "multicast_scouting = false\n"
        f'[base_driver.serial]\nport = "{robot.port}"\nreconnect_s = 0.2\n'
    )
    try:
        with Node("test", loopback(listen_port=port)) as node:
            child = spawn(
                "-m", "mecanav", "run", "base_driver", "--config", str(config)
            )
            odom: queue.Queue[Odometry] = queue.Queue()
            state: queue.Queue[WheelState] = queue.Queue()
            imu: queue.Queue[Imu] = queue.Queue()
            node.subscribe(node.keys.odom_wheel, odom.put)
            node.subscribe(node.keys.base_state, state.put)
            node.subscribe(node.keys.imu_mpu, imu.put)
            node.publisher(node.keys.cmd_vel)
            _until_state(
                state,
                lambda s: s.link == "connected" and s.imu_ok,
                "connected with a working IMU",
                timeout_s=20,
            )
            _turn(node, 0.0, 0.5)  # the driver acts on cmd_vel from now on
            robot.fw.set_dmp_status(1)
            failed = _until_state(state, lambda s: not s.imu_ok, "imu_ok false")
            assert failed.link == "connected" and child.poll() is None
            # The driver put every IMU message of the telemetry before the
            # failure ahead of this state, on the same link: all are here.
            while not imu.empty():
                imu.get_nowait()
            _turn(node, 0.8, 2.0)  # ~1.6 rad on the encoders alone
            assert imu.empty()  # no IMU messages from a failed DMP
            during = _latest(odom)
            turned = robot.truth()[2]
            error_failed = _yaw_error(during, robot)
            robot.fw.set_dmp_status(0)
            _until_state(state, lambda s: s.imu_ok, "imu_ok true again")
            back = _until(imu, lambda m: True, "imu/mpu message from the DMP back")
            # 0.3 s of odometry on the MPU again: time for a jump to show.
            settled = _until(
                odom,
                lambda m: m.stamp_ns >= back.stamp_ns + 300_000_000,
                "odometry 0.3 s after the DMP came back",
            )
            error_back = _yaw_error(settled, robot)
            print(
                f"\nturned {turned:.2f} rad with a failed DMP: heading error "
                f"{error_failed:.4f} rad; after it came back {error_back:.4f} rad"
            )
            assert turned > 1.0
            assert error_failed < 0.02
            assert error_back < 0.02
            assert child.poll() is None
    finally:
        robot.close()
