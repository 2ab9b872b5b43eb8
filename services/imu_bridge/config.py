"""Configuration of the imu_bridge service (the ``[imu_bridge]`` section)."""

from __future__ import annotations

from typing import Annotated, Literal

from msgspec import Meta

from mecanav.settings import NonNegative, Positive, Section

Port = Annotated[int, Meta(ge=0, le=65535)]
Sensor = Literal["accelerometer", "gyroscope", "rotation_vector"]


class SensorServerConfig(Section, frozen=True, kw_only=True):
    """Sensor Server: the phone is a WebSocket server (default port 8080)."""

    host: str = "192.168.1.50"
    port: Port = 8080
    sensors: tuple[Sensor, ...] = ("accelerometer", "gyroscope", "rotation_vector")


class HyperImuConfig(Section, frozen=True, kw_only=True):
    """HyperIMU: the phone connects to us; CSV in the app's sensor order.

    ``order`` names the sensors as enabled in the app, 3 values each; other
    names (e.g. ``"magnetometer"``) are read and skipped.
    """

    transport: Literal["udp", "tcp"] = "udp"
    bind_host: str = "0.0.0.0"
    port: Port = 2055
    order: tuple[str, ...] = ("accelerometer", "gyroscope", "rotation_vector")
    max_line_bytes: Annotated[int, Meta(gt=0)] = 1024


class PhyphoxBuffers(Section, frozen=True, kw_only=True):
    x: str
    y: str
    z: str
    time: str


class PhyphoxConfig(Section, frozen=True, kw_only=True):
    """phyphox remote access: HTTP polling of ``/get`` (default port 8080).

    ``sensors`` are read from the experiment's buffers named below (those of
    phyphox's "Acceleration with g" and "Gyroscope" experiments).
    """

    host: str = "192.168.1.50"
    port: Port = 8080
    period_s: Positive = 0.05
    timeout_s: Positive = 1.0
    sensors: tuple[Literal["accelerometer", "gyroscope"], ...] = (
        "accelerometer",
        "gyroscope",
    )
    accelerometer: PhyphoxBuffers = PhyphoxBuffers(
        x="accX", y="accY", z="accZ", time="acc_time"
    )
    gyroscope: PhyphoxBuffers = PhyphoxBuffers(
        x="gyrX", y="gyrY", z="gyrZ", time="gyr_time"
    )
    start_measurement: bool = True


class CovarianceConfig(Section, frozen=True, kw_only=True):
    """Diagonal variances; the seed's android_sensors_driver fixed values."""

    orientation: NonNegative = 0.001
    angular_velocity: NonNegative = 0.0025
    linear_acceleration: NonNegative = 0.01


class ClockConfig(Section, frozen=True, kw_only=True):
    """Phone → robot clock estimator windows (see mecanav.device_clock.ClockParams)."""

    bucket_s: Positive = 1.0
    window_s: Positive = 30.0
    jump_s: Positive = 5.0
    min_span_s: Positive = 10.0
    max_drift_ppm: Positive = 500.0


class ImuBridgeConfig(Section, frozen=True, kw_only=True):
    """Which phone app (or the MPU6050) feeds ``imu/phone``.

    How the phone is mounted is the robot description's ``[robot.phone]``.

    The output is in ``base_link`` (fusion never sees a phone frame);
    ``frame_id`` names the phone's own frame for the transform tree.
    """

    source: Literal["sensorserver", "hyperimu", "phyphox", "mpu"] = "sensorserver"
    sensorserver: SensorServerConfig = SensorServerConfig()
    hyperimu: HyperImuConfig = HyperImuConfig()
    phyphox: PhyphoxConfig = PhyphoxConfig()
    covariance: CovarianceConfig = CovarianceConfig()
    clock: ClockConfig = ClockConfig()
    frame_id: str = "imu"
    output_frame_id: str = "base_link"
    rate_sensor: Sensor = "gyroscope"
    stale_after_s: Positive = 0.5
    reconnect_period_s: Positive = 1.0
    status_period_s: Positive = 1.0
