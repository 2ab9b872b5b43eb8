"""BaseDriver: the link state machine and the core ↔ message conversions of base_driver.

No Zenoh here: it publishes through the callables it is given, so a test can
drive it with bytes and ticks. The serial reader thread calls ``on_bytes``; the
node's loop calls ``on_cmd_vel``, ``stop``, ``tick`` and ``reset_odometry``.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Protocol

from mecanav.device_clock import ClockEstimator
from mecanav.robot import RobotDescription
from schemas import (
    Imu,
    LinkState,
    LinkStats,
    Odometry,
    Pose,
    PoseWithCovariance,
    Twist,
    TwistStamped,
    TwistWithCovariance,
    Vector3,
    WheelState,
)
from services.base_driver.config import BaseDriverConfig
from services.base_driver.core.kinematics import (
    MecanumKinematics,
    Twist2D,
)
from services.base_driver.core.limits import CommandTimeout, VelocityLimiter
from services.base_driver.core.odometry import OdometryEstimate, WheelOdometry
from services.base_driver.core.protocol import (
    PROTOCOL_VERSION,
    AckStatus,
    BaseConfig,
    BodyCommand,
    ConfigAck,
    Flag,
    Hello,
    HelloReply,
    Message,
    PidConfig,
    Telemetry,
    encode_frame,
)
from services.base_driver.core.stream import ForeignPacket, StreamDecoder
from services.base_driver.core.timebase import MicrosUnwrapper

log = logging.getLogger(__name__)


class Outputs:
    """Where the driver's messages go: one callable per topic."""

    def __init__(
        self,
        odom: Callable[[Odometry], None],
        imu: Callable[[Imu], None],
        state: Callable[[WheelState], None],
    ) -> None:
        self.odom, self.imu, self.state = odom, imu, state


class Port(Protocol):
    """What the driver needs of the serial link (``SerialLink`` or a test's)."""

    broken: bool
    opens: int

    @property
    def is_open(self) -> bool: ...

    def open(self) -> bool: ...
    def write(self, data: bytes) -> bool: ...
    def close(self) -> None: ...


class BaseDriver:
    """Commands the firmware and turns its telemetry into odometry and state."""

    def __init__(
        self,
        cfg: BaseDriverConfig,
        robot: RobotDescription,
        outputs: Outputs,
        now_ns: Callable[[], int],
    ) -> None:
        self._cfg = cfg
        self._robot = robot
        self._out = outputs
        self._now_ns = now_ns
        self._kin = MecanumKinematics(robot.half_wheelbase_m, robot.half_track_m)
        self._odometry = WheelOdometry(cfg.odometry, self._kin, robot.metres_per_count)
        self._limiter = VelocityLimiter(robot.limits)
        self._timeout = CommandTimeout(cfg.cmd_vel_timeout_s)
        self._decoder = StreamDecoder()
        self._clock = MicrosUnwrapper()
        # Firmware time → ours: telemetry keeps the time it was sampled at,
        # not the time the serial port and the scheduler let it in.
        self._stamps = ClockEstimator()
        self._lock = threading.Lock()
        self._port: Port | None = None
        self._state: LinkState = "disconnected"
        self._cmd = Twist2D()
        self._cmd_seq = 0
        self._last_tick_ns: int | None = None
        self._last_open_try = -float("inf")
        self._last_hello = -float("inf")
        self._last_telemetry = -float("inf")
        self._last_seq: int | None = None
        self._telemetry: Telemetry | None = None
        self._firmware_version = ""
        self._send_config = False
        self._reconnects = 0
        self._foreign_streak = 0
        self._foreign_version: int | None = None

    # -- inputs ---------------------------------------------------------------

    def attach(self, port: Port) -> None:
        self._port = port

    def on_cmd_vel(self, msg: TwistStamped, now_ns: int) -> None:
        """Latest velocity command (base_link, holonomic)."""
        t = msg.twist
        self._cmd = Twist2D(vx_mps=t.linear.x, vy_mps=t.linear.y, wz_rad_s=t.angular.z)
        self._timeout.feed(now_ns)

    def stop(self) -> None:
        """A refused command: brake (at the acceleration limit) until the next
        good one, rather than carry on with the last."""
        self._cmd = Twist2D()

    def reset_odometry(self, x_m: float, y_m: float, yaw_rad: float) -> None:
        with self._lock:
            self._odometry.reset(x_m, y_m, yaw_rad)

    def on_bytes(self, data: bytes) -> None:
        """Bytes from the serial port (reader thread)."""
        for msg in self._decoder.feed(data):
            self._handle(msg)

    # -- the periodic step ----------------------------------------------------

    def tick(self, now_ns: int) -> None:
        """Keep the link up and send the wheel targets; publish ``base/state``."""
        port = self._port
        now = time.monotonic()
        dt_s = (
            0.0 if self._last_tick_ns is None else (now_ns - self._last_tick_ns) * 1e-9
        )
        self._last_tick_ns = now_ns
        if port is not None:
            self._keep_link(port, now)
        want = Twist2D() if self._timeout.expired(now_ns) else self._cmd
        twist = self._limiter.limit(want, dt_s)
        if port is not None and self._state in ("connected", "silent"):
            # The body twist goes as is: the firmware owns the inverse kinematics
            # (its BASE_CONFIG geometry) and scales the wheels down together.
            self._cmd_seq = (self._cmd_seq + 1) & 0xFFFF
            port.write(
                encode_frame(
                    BodyCommand(
                        cmd_seq=self._cmd_seq,
                        vx_mps=twist.vx_mps,
                        vy_mps=twist.vy_mps,
                        wz_rad_s=twist.wz_rad_s,
                    )
                )
            )
        self._out.state(self._wheel_state(now_ns))

    def _keep_link(self, port: Port, now: float) -> None:
        scfg = self._cfg.serial
        if port.is_open and port.broken:
            port.close()
            self._set_state("disconnected")
        if not port.is_open:
            if now - self._last_open_try >= scfg.reconnect_s:
                self._last_open_try = now
                if port.open():
                    self._foreign_streak = 0
                    if port.opens > 1:
                        self._reconnects += 1
                    self._set_state("handshaking")
                    self._last_hello = -float("inf")
            return
        if (
            self._state == "connected"
            and now - self._last_telemetry > scfg.link_timeout_s
        ):
            self._set_state("silent")
        if self._state in ("handshaking", "silent"):
            if now - self._last_hello >= scfg.hello_timeout_s / 4:
                self._last_hello = now
                port.write(encode_frame(Hello(nonce=port.opens)))
        if self._send_config:
            self._send_config = False
            port.write(encode_frame(self._base_config()))
            port.write(encode_frame(self._pid_config()))
            self._limiter.reset()

    # -- telemetry --------------------------------------------------------------

    def _handle(self, msg: Message | ForeignPacket) -> None:
        if type(msg) is ForeignPacket:
            self._on_foreign(msg.version)
            return
        self._foreign_streak = 0
        if self._foreign_version is not None and type(msg) is not HelloReply:
            return  # refused until a HelloReply of our protocol arrives
        match msg:
            case Telemetry():
                self._on_telemetry(msg)
            case HelloReply(protocol_version=version) if version != PROTOCOL_VERSION:
                self._on_foreign(version, definite=True)
            case HelloReply():
                self._foreign_version = None
                self._firmware_version = (
                    f"{msg.fw_major}.{msg.fw_minor}.{msg.fw_patch} "
                    f"(protocol {msg.protocol_version})"
                )
                self._send_config = True
                self._last_telemetry = time.monotonic()
                self._set_state("connected")
            case ConfigAck(status=status) if status != AckStatus.ACCEPTED:
                log.error("firmware rejected config message 0x%02X", msg.acked_type)

    def _on_foreign(self, version: int, definite: bool = False) -> None:
        """Packets of another protocol version: after ``version_mismatch_packets``
        in a row (or a HelloReply naming another version) the firmware is refused:
        no commands or config go out and ``problem`` says why, until a HelloReply
        of this protocol arrives (the firmware was flashed to match)."""
        self._foreign_streak += 1
        limit = self._cfg.serial.version_mismatch_packets
        if not definite and self._foreign_streak < limit:
            return
        if self._foreign_version != version:
            self._foreign_version = version
            log.error("%s", self.problem)
        self._firmware_version = ""
        self._telemetry = None
        self._send_config = False
        self._set_state("handshaking")

    @property
    def problem(self) -> str:
        """Why the link cannot work as it is ("" if nothing is known to be wrong)."""
        if self._foreign_version is None:
            return ""
        return (
            f"firmware speaks protocol version {self._foreign_version}, base_driver "
            f"speaks {PROTOCOL_VERSION}: refusing it; flash the firmware built from "
            "this checkout (firmware/)"
        )

    def _on_telemetry(self, t: Telemetry) -> None:
        if self._last_seq is not None and t.seq < self._last_seq:
            log.warning(
                "firmware restarted (telemetry seq %d after %d)", t.seq, self._last_seq
            )
            self._set_state("handshaking")
            self._stamps.restart()
            with self._lock:
                self._odometry.rebase()
        self._last_seq = t.seq
        self._last_telemetry = time.monotonic()
        if self._state == "silent":
            self._set_state("connected")
        firmware_ns = self._clock.update(t.micros)
        stamp_ns = self._stamps.stamp(firmware_ns, self._now_ns())
        imu_ok = not t.flags & (Flag.DMP_FAILED | Flag.IMU_STALE)
        q = t.orientation
        yaw = q.yaw if imu_ok else None
        with self._lock:
            est = self._odometry.update(t.counts, firmware_ns, yaw)
        self._telemetry = t
        self._out.odom(self._odometry_message(est, stamp_ns))
        if imu_ok:
            self._out.imu(self._imu_message(t, stamp_ns))

    def _odometry_message(self, est: OdometryEstimate, stamp_ns: int) -> Odometry:
        c = est.covariance
        p = self._cfg.odom_output.planar_var
        pose_cov = [0.0] * 36
        for i, a in enumerate((0, 1, 5)):
            for j, b in enumerate((0, 1, 5)):
                pose_cov[6 * a + b] = float(c[i, j])
        for k in (2, 3, 4):
            pose_cov[7 * k] = p
        lin, ang = (
            self._cfg.odom_output.twist_linear_var,
            self._cfg.odom_output.twist_angular_var,
        )
        twist_cov = [0.0] * 36
        for k, v in enumerate((lin, lin, p, p, p, ang)):
            twist_cov[7 * k] = v
        frames = self._cfg.frames
        return Odometry(
            stamp_ns=stamp_ns,
            frame_id=frames.odom,
            child_frame_id=frames.base,
            pose=PoseWithCovariance(
                pose=Pose.planar(est.x_m, est.y_m, est.yaw_rad),
                covariance=tuple(pose_cov),
            ),
            twist=TwistWithCovariance(
                twist=Twist(
                    linear=Vector3(x=est.vx_mps, y=est.vy_mps),
                    angular=Vector3(z=est.wz_rad_s),
                ),
                covariance=tuple(twist_cov),
            ),
        )

    def _imu_message(self, t: Telemetry, stamp_ns: int) -> Imu:
        n = self._cfg.imu

        def diag(v: float) -> tuple[float, ...]:
            return (v, 0.0, 0.0, 0.0, v, 0.0, 0.0, 0.0, v)

        return Imu(
            stamp_ns=stamp_ns,
            frame_id=self._cfg.frames.imu,
            orientation=t.orientation,
            orientation_covariance=diag(n.orientation_var),
            angular_velocity=t.gyro_rad_s,
            angular_velocity_covariance=diag(n.angular_velocity_var),
            linear_acceleration=t.accel_mps2,
            linear_acceleration_covariance=diag(n.linear_acceleration_var),
        )

    def _wheel_state(self, now_ns: int) -> WheelState:
        t = self._telemetry
        s = self._decoder.stats()
        stats = LinkStats(
            bytes_in=s.bytes_in,
            frames_ok=s.frames_ok,
            crc_errors=s.crc_errors,
            bad_frames=s.framing_errors
            + s.version_errors
            + s.unknown_types
            + s.truncated,
            oversized_frames=s.oversized,
            sequence_gaps=s.seq_gaps,
            reconnects=self._reconnects,
        )
        if t is None:
            version = self._firmware_version
            if self._foreign_version is not None:
                version = (
                    f"incompatible: protocol {self._foreign_version} "
                    f"(base_driver speaks {PROTOCOL_VERSION})"
                )
            return WheelState(
                stamp_ns=now_ns,
                frame_id=self._cfg.frames.base,
                link=self._state,
                watchdog_tripped=True,
                imu_ok=False,
                firmware_version=version,
                stats=stats,
            )
        return WheelState(
            stamp_ns=now_ns,
            frame_id=self._cfg.frames.base,
            targets_mps=t.target_mps,
            speeds_mps=t.speed_mps,
            counts=t.counts,
            pwm=t.pwm,
            link=self._state,
            watchdog_tripped=bool(t.flags & Flag.WATCHDOG),
            imu_ok=not t.flags & (Flag.DMP_FAILED | Flag.IMU_STALE),
            firmware_flags=t.flags,
            firmware_version=self._firmware_version,
            loop_time_us=t.busy_us_max,
            stats=stats,
        )

    # -- firmware configuration ---------------------------------------------

    def _base_config(self) -> BaseConfig:
        r, link = self._robot, self._cfg.link
        return BaseConfig(
            wheel_diameter_m=r.wheel_diameter_m,
            half_wheelbase_m=r.half_wheelbase_m,
            half_track_m=r.half_track_m,
            counts_per_rev=r.counts_per_rev,
            telemetry_period_us=round(1e6 / link.telemetry_rate_hz),
            watchdog_timeout_us=round(link.watchdog_timeout_s * 1e6),
        )

    def _pid_config(self) -> PidConfig:
        p = self._cfg.pid
        return PidConfig(
            kp=p.kp,
            ki=p.ki,
            kd=p.kd,
            kff=p.kff,
            i_limit_pwm=p.i_limit_pwm,
            max_wheel_mps=p.max_wheel_mps,
            pwm_max=p.pwm_max,
        )

    def _set_state(self, state: LinkState) -> None:
        if state != self._state:
            log.info("link %s -> %s", self._state, state)
            self._state = state

    @property
    def state(self) -> LinkState:
        return self._state
