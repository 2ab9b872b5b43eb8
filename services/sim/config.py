"""SimConfig: the ``[sim]`` section of the robot's TOML file.

Defaults come from the seed robot where it published a number (motor
no-load speed 320 rpm, thesis Table 2.1; Delta-2A 0.13-8 m, 4-10 Hz, thesis
Table 2.2 and ``docs/devices.md``) and otherwise from data sheets
(MPU6050 gyro noise 0.005 °/s/√Hz) or typical values, named as such.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from msgspec import Meta

from mecanav.settings import NonNegative, Positive, Probability, Section, require_below

SlipRatio = Annotated[float, Meta(ge=-0.5, lt=1.0)]


class MotorConfig(Section, frozen=True, kw_only=True):
    """DC gearmotors as first-order systems from PWM to wheel speed."""

    # Time constant of the wheel speed's step response (typical small gearmotor).
    time_constant_s: Positive = 0.06
    # Wheel speed at PWM 255: the 1:34 motor's 320 rpm no-load speed (Table 2.1).
    full_pwm_speed_rad_s: Positive = 320.0 * 2.0 * math.pi / 60.0
    # |PWM| below this does not turn the wheel (static friction).
    deadband_pwm: Annotated[int, Meta(ge=0, le=254)] = 10


class SlipPatch(Section, frozen=True, kw_only=True):
    """A slippery rectangle of floor (world frame, metres)."""

    x_min: float
    y_min: float
    x_max: float
    y_max: float
    slip_mean: SlipRatio = 0.3

    def __post_init__(self) -> None:
        require_below(self, "x_min", "x_max")
        require_below(self, "y_min", "y_max")


class SlipConfig(Section, frozen=True, kw_only=True):
    """Per-wheel effective slip ratio: ground speed = (1 − s) · ω · r.

    s is an Ornstein-Uhlenbeck process per wheel around ``mean`` (around a
    patch's ``slip_mean`` while the robot's centre is on it). The default
    (2 % mean, 3 % spread, 0.5 s correlation) gives wheel odometry that drifts
    by a few percent of the distance driven, typical of mecanum rollers.
    """

    mean: SlipRatio = 0.02
    std: NonNegative = 0.03
    correlation_time_s: Positive = 0.5
    # Slippery floor areas (TOML has no null, so an empty list means none).
    patches: list[SlipPatch] = []


class MpuConfig(Section, frozen=True, kw_only=True):
    """MPU6050 with the DMP (i2cdevlib MotionApps 2.0), as the firmware reads it."""

    rate_hz: Positive = 100.0
    # DMP yaw drift: the drift rate is drawn once per run from N(0, this).
    yaw_drift_std_rad_s: NonNegative = 2e-4
    yaw_noise_rad: NonNegative = 1e-3
    # Residual gyro bias after calibration: drawn once per axis from N(0, this).
    gyro_bias_std_rad_s: NonNegative = 2e-3
    # 0.005 °/s/√Hz noise density at 100 Hz bandwidth ≈ 0.05 °/s.
    gyro_noise_rad_s: NonNegative = 8.7e-4
    accel_noise_m_s2: NonNegative = 0.04
    # DMP FIFO scaling: +1 g = 8192 (docs/devices.md); gyro at ±2000 °/s (unverified).
    accel_lsb_per_g: Positive = 8192.0
    gyro_lsb_per_dps: Positive = 16.4


class PhoneConfig(Section, frozen=True, kw_only=True):
    """The phone on the robot: its sensors and the app that sends them."""

    source: Literal["hyperimu", "sensorserver"] = "hyperimu"
    rate_hz: Positive = 50.0
    # Map +x measured from east (the rotation vector's world frame is ENU).
    heading_offset_rad: float = 0.0
    rotation_noise_rad: NonNegative = 5e-3
    gyro_bias_std_rad_s: NonNegative = 1e-3
    gyro_noise_rad_s: NonNegative = 3e-3
    accel_noise_m_s2: NonNegative = 0.05
    # HyperIMU: sensors in the order set in the app, 3 values each.
    hyperimu_sensors: tuple[
        Literal["accelerometer", "gyroscope", "rotation_vector"], ...
    ] = ("accelerometer", "gyroscope", "rotation_vector")
    hyperimu_timestamp: bool = True
    hyperimu_line_end: Literal["\r\n", "#"] = "\r\n"


class SimLidarConfig(Section, frozen=True, kw_only=True):
    """Delta-2A: Table 2.2 of the thesis and ``docs/devices.md``."""

    rotation_hz: Annotated[float, Meta(ge=4.0, le=10.0)] = 7.0
    # 16 frames per turn (protocol); 23 samples each gives 368 per turn.
    samples_per_frame: Annotated[int, Meta(ge=1, le=81)] = 23
    min_range_m: Positive = 0.13
    max_range_m: Annotated[float, Meta(gt=0.0, le=16.0)] = 8.0
    range_noise_m: NonNegative = 0.01
    # Noise that grows with range: sigma = range_noise_m + this · range.
    range_noise_per_m: NonNegative = 0.002
    dropout_probability: Probability = 0.01
    # Beyond this incidence angle (from the surface normal) returns are weak.
    grazing_angle_rad: Annotated[float, Meta(gt=0.0, le=math.pi / 2)] = math.radians(
        75.0
    )
    grazing_dropout_probability: Probability = 0.7
    quality: Annotated[int, Meta(ge=1, le=255)] = 180
    protocol_version: Literal[0, 1] = 1
    # Frames ray-cast together (speed); each still uses its samples' own poses,
    # but they are returned together, up to (n − 1) frames after the first is
    # due. More than 1 delays the scans as no real head does (4: 27 ms at 7 Hz,
    # which a scan matcher fused with the other sensors sees as a lag).
    frames_per_batch: Annotated[int, Meta(ge=1, le=16)] = 1
    # Device angles grow clockwise seen from above, as on most spinning lidars.
    clockwise: bool = True

    def __post_init__(self) -> None:
        require_below(self, "min_range_m", "max_range_m")


class WireConfig(Section, frozen=True, kw_only=True):
    """Where the node presents the simulated devices to the drivers."""

    # A symlink to the pseudo-terminal carrying the Delta-2A's bytes; the
    # lidar service opens it as it would /dev/ttyUSB0.
    lidar_link: str = "/tmp/mecanav/lidar"
    # A symlink to the pseudo-terminal of the firmware in the loop; base_driver
    # opens it as it would the Due's /dev/ttyACM0.
    firmware_link: str = "/tmp/mecanav/base"
    # HyperIMU: the phone is the UDP client, imu_bridge listens here.
    phone_host: str = "127.0.0.1"
    phone_port: Annotated[int, Meta(ge=1, le=65535)] = 2055
    # Sensor Server: the phone is the WebSocket server (the app's default port).
    sensorserver_host: str = "127.0.0.1"
    sensorserver_port: Annotated[int, Meta(ge=0, le=65535)] = 8080
    truth_rate_hz: Positive = 50.0
    # Followers carry the time on between two messages at its speed
    # (mecanav.runtime.clock.FollowedClock); each message wakes all of them.
    # At speed 0 time moves only with the messages: in steps of 1/rate.
    clock_rate_hz: Positive = 20.0
    # Warn when the simulation falls this far behind the requested speed.
    lag_warning_s: Positive = 0.5


class SimConfig(Section, frozen=True, kw_only=True):
    """Everything the simulator needs beyond the world and the robot description."""

    # A built-in world's name (``mecanav sim worlds``) or a world file's path.
    world: str = "lab"
    # Fixed step: 100 Hz, the firmware's control and MPU6050 output rate.
    dt_s: Annotated[float, Meta(gt=0.0, le=0.02)] = 0.01
    # Simulated seconds per wall second; 0 runs as fast as the machine can.
    speed: NonNegative = 1.0
    seed: Annotated[int, Meta(ge=0)] = 0
    # Cells at or above this value are solid in the world's truth.
    solid_min: Annotated[int, Meta(ge=1, le=100)] = 50
    # A new collision event only after this long without contact.
    collision_debounce_s: NonNegative = 0.5
    motor: MotorConfig = MotorConfig()
    slip: SlipConfig = SlipConfig()
    mpu: MpuConfig = MpuConfig()
    phone: PhoneConfig = PhoneConfig()
    lidar: SimLidarConfig = SimLidarConfig()
    wire: WireConfig = WireConfig()
