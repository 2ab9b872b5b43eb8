"""BaseDriverConfig: the ``[base_driver]`` section of the robot's TOML file."""

from __future__ import annotations

from typing import Annotated

from msgspec import Meta

from mecanav.settings import NonNegative, Positive, Section
from services.base_driver.core.params import OdometryParams

UsbId = Annotated[int, Meta(ge=0, le=0xFFFF)]


class SerialConfig(Section, frozen=True, kw_only=True):
    """Where the Due is: an explicit port, or the first USB device matching vid/pid."""

    port: str = ""
    """e.g. "/dev/ttyACM0"; empty = find by USB id."""
    baud: Annotated[int, Meta(gt=0)] = 115_200
    usb_vid: UsbId = 0x2341
    """Arduino SA."""
    usb_pids: tuple[UsbId, ...] = (0x003D, 0x003E)
    """Due programming port, Due native port."""
    reconnect_s: Positive = 1.0
    """Wait between attempts while the port is missing."""
    hello_timeout_s: Positive = 2.0
    """No HelloReply within this → try again (the Due resets when the port opens)."""
    link_timeout_s: Positive = 0.5
    """No telemetry for this long → the link is reported down."""
    version_mismatch_packets: Annotated[int, Meta(ge=1)] = 3
    """This many good-CRC packets of another protocol version in a row (a firmware
    of another version: its 50 Hz telemetry) → the firmware is refused."""


class PidGains(Section, frozen=True, kw_only=True):
    """Wheel-speed PID sent to the firmware (PID_CONFIG); PWM counts per SI unit.

    Tuned on the first-order model of the seed's motor (320 rpm no-load,
    1.257 m/s at PWM 255, τ ≈ 80 ms): 5 % settling in ~0.1 s, no overshoot > 3 %.
    The seed's kp 3, ki 1 acted on speeds scaled by 67 (thesis Appendix A).
    """

    kp: NonNegative = 300.0
    ki: NonNegative = 1000.0
    kd: NonNegative = 0.0
    kff: NonNegative = 200.0
    i_limit_pwm: NonNegative = 100.0
    max_wheel_mps: Positive = 1.25
    """The firmware scales a body command's four wheel speeds down together to this."""
    pwm_max: Annotated[int, Meta(ge=1, le=255)] = 255


class FirmwareLink(Section, frozen=True, kw_only=True):
    """Timing the driver asks of the firmware (BASE_CONFIG)."""

    telemetry_rate_hz: Annotated[float, Meta(ge=1.0, le=200.0)] = 50.0
    watchdog_timeout_s: Annotated[float, Meta(ge=0.02, le=5.0)] = 0.3
    command_rate_hz: Annotated[float, Meta(ge=5.0, le=200.0)] = 20.0
    """How often the driver re-sends the wheel targets (feeds the watchdog)."""


class FrameIds(Section, frozen=True, kw_only=True):
    odom: str = "odom"
    base: str = "base_link"
    imu: str = "imu"


class ImuNoise(Section, frozen=True, kw_only=True):
    """Variances published with ``imu/mpu`` (rad², (rad/s)², (m/s²)²)."""

    orientation_var: NonNegative = 1.0e-3
    angular_velocity_var: NonNegative = 2.5e-3
    linear_acceleration_var: NonNegative = 1.0e-2


class OdomOutput(Section, frozen=True, kw_only=True):
    """Fixed parts of the published ``odom/wheel`` covariances.

    The pose's x, y, yaw block comes from the odometry model (``odometry``);
    z, roll and pitch are known to be ~0 for a planar base.
    """

    planar_var: NonNegative = 1.0e-6
    twist_linear_var: NonNegative = 1.0e-4
    """(m/s)²: about 1 cm/s."""
    twist_angular_var: NonNegative = 1.0e-3
    """(rad/s)²."""


class BaseDriverConfig(Section, frozen=True, kw_only=True):
    """Everything base_driver reads from config.

    Geometry and velocity limits come from the shared ``RobotDescription``.
    """

    serial: SerialConfig = SerialConfig()
    pid: PidGains = PidGains()
    link: FirmwareLink = FirmwareLink()
    odometry: OdometryParams = OdometryParams()
    odom_output: OdomOutput = OdomOutput()
    frames: FrameIds = FrameIds()
    imu: ImuNoise = ImuNoise()
    # Zero is commanded this long after the last cmd_vel (5 planner periods,
    # 2.5 of teleop's), so that with the ramp down at the acceleration limits
    # the robot is at rest within 0.5 s of losing its commander (issue 12).
    cmd_vel_timeout_s: Positive = 0.25
    # How often status/base_driver (link level, the runtime's drop counters) goes out.
    status_period_s: Positive = 1.0
