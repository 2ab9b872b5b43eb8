"""The real base_driver process on a pseudo-terminal to the firmware host library.

A thread plays the robot: the firmware core (``libmecanav_fw.so``) stepped in
real time every 2 ms, four first-order motors (τ 80 ms, no slip), a simulated
MPU6050 and a pty in place of the Due's USB serial port, with bursts of
garbage injected into the stream. The test commands paths over Zenoh and
compares ``odom/wheel`` with the closed-form path of the commands and with the
simulated truth.

The closed-form path is the body twist of every BODY_COMMAND the firmware got,
integrated exactly (constant twist per control period, SE(2) exponential) over
the control periods the firmware ran it in. It is independent of the motor
model and of the odometry, and unlike the nominal path it includes what the
driver made of cmd_vel: sampled at its command rate (50 Hz here), ramped at the
acceleration limits, paced by the wall clock. With no slip the wheels cover
exactly what was commanded once they are at rest: the speed PID's integral is
then back to zero, so Σ (target − measured)·dt = 0 and the travel Σ measured·dt
equals Σ target·dt (to its PWM rounding, ~0.5 mm).
"""

from __future__ import annotations

import math
import os
import queue
import threading
import time
import tty
from pathlib import Path

import numpy as np
import pytest

from mecanav import firmware_host as fwlib
from mecanav.runtime import Node, ServiceError
from schemas import (
    Odometry,
    Pose,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
    ResetOdometryRequest,
    Twist,
    TwistStamped,
    Vector3,
    WheelState,
)
from services.base_driver.core.protocol import BodyCommand
from services.base_driver.core.stream import StreamDecoder
from tests.conftest import loopback, wait_until

pytestmark = [
    pytest.mark.slow,
    pytest.mark.timeout(120),
    pytest.mark.needs_firmware,
]

MPC = math.pi * 0.075 / 48_960
K = 0.2  # a + b
PINV = 0.25 * np.array([[1, 1, 1, 1], [-1, 1, 1, -1], [-1 / K, 1 / K, -1 / K, 1 / K]])


class PtyRobot(threading.Thread):
    """Firmware + motors + MPU behind a pty, paced by the wall clock."""

    STEP_US = 2000
    # The firmware's PID runs every 10 ms from its first step (step 1), i.e. in
    # the steps 6, 11, 16, ...; each uses the latest target over the 10 ms before.
    CONTROL_STEPS = 5

    def __init__(self, seed: int, port: Path) -> None:
        super().__init__(daemon=True)
        self.port = port  # a symlink to the pty, like a udev rule's /dev/ttyDUE
        self._plug()
        self.fw = fwlib.HostFirmware()
        self.rng = np.random.default_rng(seed)
        self.v = np.zeros(4)
        self.x = np.zeros(4)
        self.pwm = np.zeros(4)
        self.pose = np.zeros(3)  # truth: x, y, yaw in the start frame
        self.garbage_bytes = 0
        self.commands = StreamDecoder()  # what the driver sends the firmware
        self.command = np.zeros(3)  # latest BODY_COMMAND: vx, vy, wz
        self.commanded = np.zeros(3)  # its closed-form path: x, y, yaw
        self.lock = threading.Lock()
        self.stop_event = threading.Event()
        self.gain = 320 / 60 * math.pi * 0.075 / 255

    def _plug(self) -> None:
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self.master, False)
        self.port.symlink_to(os.ttyname(self._slave))

    def unplug(self) -> None:
        """The USB cable comes out: the device node disappears."""
        with self.lock:
            self.port.unlink()
            os.close(self.master)
            os.close(self._slave)
            self.master = -1

    def replug(self) -> None:
        with self.lock:
            self._plug()

    def run(self) -> None:
        """Step the firmware so that its time keeps up with the wall clock.

        When the thread was starved it runs the missed steps back to back
        (serial bytes then arrive in larger chunks, as they would from a USB
        adapter), so the robot's travel matches the commanded durations.
        """
        t0 = time.perf_counter()
        step = 0
        while not self.stop_event.is_set():
            due = int((time.perf_counter() - t0) * 1e6 / self.STEP_US)
            if due <= step:
                time.sleep(self.STEP_US * 1e-6 / 2)  # paced: the next step is due
                continue
            with self.lock:
                master = self.master
            try:
                data = os.read(master, 4096) if master >= 0 else b""
            except (BlockingIOError, OSError):
                data = b""
            if data:
                self.fw.feed_rx(data)
                for msg in self.commands.feed(data):
                    if type(msg) is BodyCommand:
                        self.command = np.array([msg.vx_mps, msg.vy_mps, msg.wz_rad_s])
            out = bytearray()
            for _ in range(min(due - step, 100)):
                step += 1
                out += self._step(step)
            if out and master >= 0:
                try:
                    os.write(master, bytes(out))
                except (BlockingIOError, OSError):
                    pass  # nobody reading yet: the bytes are lost, as on a UART

    def _step(self, step: int) -> bytes:
        self._advance(self.STEP_US * 1e-6)
        counts = [int(c) for c in np.floor(self.x / MPC)]
        dmp = None
        if step % 5 == 0:
            yaw = self.pose[2]
            dmp = fwlib.dmp_packet(
                (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)),
                (0.0, 0.0, 0.0),
                (0.0, 0.0, 9.80665),
            )
        self.pwm = np.array(self.fw.step(step * self.STEP_US, counts, dmp), dtype=float)
        if step > 1 and (step - 1) % self.CONTROL_STEPS == 0:
            self._integrate_command()
        out = self.fw.take_tx()
        if step % 250 == 0:  # every 0.5 s a burst of line noise
            junk = self.rng.integers(0, 256, size=40, dtype=np.uint8).tobytes()
            out += junk + b"\x00"
            self.garbage_bytes += len(junk) + 1
        return out

    def _advance(self, dt: float) -> None:
        h = dt / 10
        with self.lock:
            for _ in range(10):
                self.v += h * (self.gain * self.pwm - self.v) / 0.08
                self.x += h * self.v
                vx, vy, wz = PINV @ self.v
                c, s = math.cos(self.pose[2]), math.sin(self.pose[2])
                self.pose += h * np.array([c * vx - s * vy, s * vx + c * vy, wz])

    def _integrate_command(self) -> None:
        """One control period of the latest command, exactly: constant twist."""
        h = self.CONTROL_STEPS * self.STEP_US * 1e-6
        vx, vy, wz = self.command * h
        if abs(wz) > 1e-12:
            s, c = math.sin(wz) / wz, (1.0 - math.cos(wz)) / wz
        else:
            s, c = 1.0, 0.0
        bx, by = s * vx - c * vy, c * vx + s * vy
        with self.lock:
            yaw = self.commanded[2]
            self.commanded += (
                math.cos(yaw) * bx - math.sin(yaw) * by,
                math.sin(yaw) * bx + math.cos(yaw) * by,
                wz,
            )

    def commanded_path(self) -> np.ndarray:
        """Where the commands the firmware ran take the robot, in closed form."""
        with self.lock:
            return self.commanded.copy()

    def truth(self) -> np.ndarray:
        with self.lock:
            return self.pose.copy()

    def close(self) -> None:
        self.stop_event.set()
        self.join(timeout=2)
        self.fw.close()
        if self.master >= 0:
            os.close(self.master)
            os.close(self._slave)


@pytest.fixture
def robot(tmp_path):
    r = PtyRobot(seed=0, port=tmp_path / "ttyDUE")
    r.start()
    yield r
    r.close()


@pytest.fixture
def driver(robot, port, spawn, tmp_path):
    config = tmp_path / "robot.toml"
    config.write_text(
        f'[zenoh]\nmode = "peer"\nconnect = ["tcp/127.0.0.1:{port}"]\n'
        "multicast_scouting = false\n"
        f'[base_driver.serial]\nport = "{robot.port}"\nreconnect_s = 0.2\n'
        "[base_driver.link]\ncommand_rate_hz = 50.0\n"
    )
    with Node("test", loopback(listen_port=port)) as node:
        child = spawn("-m", "mecanav", "run", "base_driver", "--config", str(config))
        odom: queue.Queue[Odometry] = queue.Queue()
        state: queue.Queue[WheelState] = queue.Queue()
        node.subscribe(node.keys.odom_wheel, odom.put)
        node.subscribe(node.keys.base_state, state.put)
        node.publisher(node.keys.cmd_vel)  # declared early: routes settle meanwhile
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            try:
                s = state.get(timeout=0.5)
            except queue.Empty:
                assert child.poll() is None, child.stderr.read()
                continue
            if s.link == "connected" and s.firmware_version:
                break
        else:
            pytest.fail("base_driver never connected to the pty firmware")
        _warm_up(node, state)
        yield node, odom, state, child


def _warm_up(node: Node, state: queue.Queue) -> None:
    """Creep until the driver's targets move, so cmd_vel's route is known to work."""
    pub = node.publisher(node.keys.cmd_vel)
    creep = TwistStamped(twist=Twist(linear=Vector3(x=0.02)))
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        pub.put(creep)
        try:
            if any(state.get(timeout=0.05).targets_mps):
                break
        except queue.Empty:
            continue
    else:
        pytest.fail("base_driver never acted on cmd_vel")
    _drive(node, lambda t: (0.0, 0.0), 0.6)


def _drive(
    node: Node, velocity, duration_s: float, wz: float = 0.0, rate_hz: float = 50.0
) -> None:
    """Publish cmd_vel = (velocity(t), wz) at rate_hz for duration_s."""
    pub = node.publisher(node.keys.cmd_vel)
    t0 = time.monotonic()
    while (t := time.monotonic() - t0) < duration_s:
        vx, vy = velocity(t)
        pub.put(
            TwistStamped(twist=Twist(linear=Vector3(x=vx, y=vy), angular=Vector3(z=wz)))
        )
        # Wake at the end of the period, or exactly at the end of the drive, so
        # that the next command (the caller's stop) is not up to a period late.
        node.wait(min(1.0 / rate_hz, duration_s - (time.monotonic() - t0)))


def _stop_and_read(node: Node, odom: queue.Queue, robot: PtyRobot) -> Odometry:
    """Command zero until the wheels are at rest, return the newest odometry.

    "At rest" is the model's wheels below 0.5 mm/s, not a fixed wait: after a
    stop the speed PID gives back what its integral still holds (up to ~1 cm
    after a ramp the driver's ticks made uneven) through a slow tail, its
    integral pole ki·g / (1 + kp·g) ≈ 2 /s (g = 1.257 m/s / 255 PWM), so 0.6 s
    after the stop command the wheels can still be creeping at ~1 cm/s.
    """
    _drive(node, lambda t: (0.0, 0.0), 0.6)
    deadline = time.monotonic() + 10.0
    while float(np.max(np.abs(robot.v))) > 5e-4:
        assert time.monotonic() < deadline, f"wheels never stopped: {robot.v} m/s"
        _drive(node, lambda t: (0.0, 0.0), 0.1)
    _drive(node, lambda t: (0.0, 0.0), 0.1)  # the last telemetry after the stop
    latest = None
    while True:
        try:
            latest = odom.get_nowait()
        except queue.Empty:
            return latest


def _reset(node: Node) -> None:
    node.call(node.keys.reset_odometry, ResetOdometryRequest(), timeout_s=5)


def test_square_and_circle_match_closed_form_and_survive_garbage(driver, robot):
    """Each leg ends at rest. Odometry is within 1 cm of the closed-form path of
    the commands the firmware ran and of the simulated robot (measured ≤ 0.7 mm
    and ≤ 0.02 mm at load 4-8).

    The commanded path is the nominal square and circle only as far as the wall
    clock allows: a leg lasts from the first to the last of the driver's 50 Hz
    ticks that saw it, and on a 2-core machine shared by several stacks the
    commands can be tens of ms late (one leg came out 1.030 m long at load 8,
    the odometry 0.6 mm from it). So the nominal corners are checked at 5 cm
    (measured ≤ 2.1 mm at load 4-6; the circle's closure 1.7-11.5 mm, its 2π s
    not being a whole number of 20 ms periods): that the commands were the
    square, not how well the odometry follows them.
    """
    node, odom, state, child = driver
    _reset(node)
    start, commanded = robot.truth(), robot.commanded_path()
    speed, side_s = 0.5, 2.0  # 1 m sides
    expected = [(1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (0.0, 0.0)]
    legs = ((speed, 0.0), (0.0, speed), (-speed, 0.0), (0.0, -speed))
    for (vx, vy), (ex, ey) in zip(legs, expected, strict=True):
        _drive(node, lambda t, vx=vx, vy=vy: (vx, vy), side_s)
        end = _stop_and_read(node, odom, robot)
        truth = robot.truth() - start
        closed_form = robot.commanded_path() - commanded
        p = end.pose.pose.position
        where = f"odom ({p.x:.4f}, {p.y:.4f}), commands {closed_form}, truth {truth}"
        assert math.hypot(p.x - closed_form[0], p.y - closed_form[1]) <= 0.01, where
        assert math.hypot(p.x - truth[0], p.y - truth[1]) <= 0.01, where
        assert math.hypot(p.x - ex, p.y - ey) <= 0.05, f"corner ({ex}, {ey}): {where}"
        assert abs(end.pose.pose.orientation.yaw) < 1e-3

    # A 1 m circle, holonomic (no rotation): v = 0.5 m/s turning at 1 rad/s.
    _reset(node)
    start, commanded = robot.truth(), robot.commanded_path()
    omega = 1.0
    _drive(
        node,
        lambda t: (speed * math.cos(omega * t), speed * math.sin(omega * t)),
        2 * math.pi / omega,
    )
    end = _stop_and_read(node, odom, robot)
    truth = robot.truth() - start
    closed_form = robot.commanded_path() - commanded
    p = end.pose.pose.position
    where = f"odom ({p.x:.4f}, {p.y:.4f}), commands {closed_form}, truth {truth}"
    assert math.hypot(p.x - closed_form[0], p.y - closed_form[1]) <= 0.01, where
    assert math.hypot(p.x - truth[0], p.y - truth[1]) <= 0.01, where
    assert math.hypot(p.x, p.y) <= 0.05, where  # back where the circle began

    # The garbage was seen, counted and survived.
    s = state.get(timeout=2)
    while not state.empty():
        s = state.get_nowait()
    assert robot.garbage_bytes > 0
    assert s.stats.crc_errors + s.stats.bad_frames > 0
    assert s.link == "connected"
    assert child.poll() is None


def test_driver_commands_zero_when_cmd_vel_stops(driver, robot):
    node, odom, state, _ = driver
    _drive(node, lambda t: (0.3, 0.0), 1.0)
    # Within 1 s (> cmd_vel_timeout_s) the driver itself commands zero and
    # the wheels stop.
    s = wait_until(
        "zero targets and still wheels",
        lambda: (
            (s := _latest_state(state, timeout_s=0.2)).targets_mps
            == (0.0, 0.0, 0.0, 0.0)
            and np.all(np.abs(robot.v) < 0.01)
            and s
        ),
        timeout_s=1.0,
    )
    assert not s.watchdog_tripped  # zero came from the driver, not the watchdog


def test_a_non_finite_command_brakes_and_a_nan_reset_is_refused(driver, robot):
    """cmd_vel at ±inf or NaN drove at the limit before (or let the next
    command skip the ramp); now it is refused at the node's door and the
    driver brakes. base/reset_odometry with NaN answered ok and left
    odom/wheel NaN; now it is refused, naming the field."""
    node, odom, state, child = driver
    _drive(node, lambda t: (0.3, 0.0), 0.6)
    pub = node.publisher(node.keys.cmd_vel)
    while not state.empty():
        state.get_nowait()
    fastest = 0.0
    t0 = time.monotonic()
    while time.monotonic() - t0 < 1.0:
        for bad in (math.inf, -math.inf, math.nan):
            pub.put(TwistStamped(twist=Twist(linear=Vector3(x=bad, y=0.1))))
        node.wait(0.02)
        while not state.empty():
            fastest = max(fastest, *map(abs, state.get_nowait().targets_mps))
    assert fastest <= 0.3 + 1e-6  # braking from 0.3 m/s, never towards the limit
    assert _latest_state(state).targets_mps == (0.0, 0.0, 0.0, 0.0)

    with pytest.raises(ServiceError, match="BadRequest.*position.x.*finite"):
        node.call(
            node.keys.reset_odometry,
            ResetOdometryRequest(
                pose=PoseWithCovarianceStamped(
                    pose=PoseWithCovariance(pose=Pose.planar(math.nan, 0.0, 0.0))
                )
            ),
            timeout_s=5,
        )
    _drive(node, lambda t: (0.0, 0.0), 0.2)
    latest = odom.get(timeout=2)
    while not odom.empty():
        latest = odom.get_nowait()
    p = latest.pose.pose.position
    assert math.isfinite(p.x) and math.isfinite(p.y)
    assert child.poll() is None


def test_a_flood_of_commands_keeps_the_link_and_the_newest_wins(driver, robot):
    """Commands are taken as they come and written at the command rate: a
    flood (every command as fast as one thread can put it, for 2 s) once made
    the serial writes time out and the link reconnect."""
    node, odom, state, child = driver
    pub = node.publisher(node.keys.cmd_vel)
    before = _latest_state(state).stats.reconnects
    sent, t0 = 0, time.monotonic()
    while time.monotonic() - t0 < 2.0:
        pub.put(TwistStamped(twist=Twist(linear=Vector3(x=0.2))))
        sent += 1
    after = _latest_state(state)
    assert sent > 2000, sent  # a flood, far above the 50 Hz command rate
    assert after.link == "connected" and after.stats.reconnects == before
    assert after.targets_mps == pytest.approx((0.2,) * 4, abs=1e-6)
    assert child.poll() is None
    _stop_and_read(node, odom, robot)


def _latest_state(state: queue.Queue, timeout_s: float = 2.0) -> WheelState:
    s = state.get(timeout=timeout_s)
    while not state.empty():
        s = state.get_nowait()
    return s


def _wait_for_link(
    state: queue.Queue, link: str, timeout_s: float = 10.0
) -> WheelState:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        s = state.get(timeout=timeout_s)
        if s.link == link:
            return s
    pytest.fail(f"base/state never reported link {link!r}")


def test_unplug_is_reported_and_the_driver_reconnects(driver, robot):
    node, odom, state, child = driver
    robot.unplug()
    down = _wait_for_link(state, "disconnected")
    assert child.poll() is None
    time.sleep(0.5)  # deliberate: several failed reopens (0.2 s apart) meanwhile
    assert _latest_state(state).link == "disconnected"
    robot.replug()
    up = _wait_for_link(state, "connected")
    assert up.stats.reconnects == down.stats.reconnects + 1
    assert child.poll() is None


def test_turning_circle_uses_the_mpu_heading(driver, robot):
    """vx 0.4 m/s turning at 0.8 rad/s: a 0.5 m radius circle, heading from the
    simulated MPU6050's DMP quaternion (the default heading source)."""
    node, odom, state, _ = driver
    _reset(node)
    start = robot.truth()
    _drive(node, lambda t: (0.4, 0.0), math.pi / 0.8, wz=0.8)  # half a turn
    end = _stop_and_read(node, odom, robot)
    truth = robot.truth() - start
    p = end.pose.pose.position
    # Truth is in the start frame too: the half circle ends ~(0, 1) at yaw ~π.
    assert math.hypot(p.x - truth[0], p.y - truth[1]) < 0.01
    yaw_error = (end.pose.pose.orientation.yaw - truth[2] + math.pi) % (2 * math.pi)
    assert abs(yaw_error - math.pi) < 2e-3  # DMP quaternion is 1/16384 resolution
    assert math.hypot(p.x - 0.0, p.y - 1.0) < 0.05
