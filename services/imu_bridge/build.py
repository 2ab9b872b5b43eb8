"""Builds the imu_bridge core's objects from an ``ImuBridgeConfig``."""

from __future__ import annotations

from .config import ImuBridgeConfig
from .core import ClockParams, CombineParams, Mounting, PhoneBridge, SensorKind


def mounting(cfg: ImuBridgeConfig) -> Mounting:
    m = cfg.mounting
    if m.preset == "rpy":
        return Mounting.from_rpy(m.roll, m.pitch, m.yaw)
    return Mounting.preset(m.preset)


def sensors(cfg: ImuBridgeConfig) -> tuple[SensorKind, ...]:
    """The sensors the configured source delivers (watched for staleness)."""
    if cfg.source == "sensorserver":
        return tuple(SensorKind(s) for s in cfg.sensorserver.sensors)
    if cfg.source == "hyperimu":
        known = {k.value for k in SensorKind}
        return tuple(SensorKind(s) for s in cfg.hyperimu.order if s in known)
    if cfg.source == "phyphox":
        p = cfg.phyphox
        return tuple(
            kind
            for kind, buffers in (
                (SensorKind.ACCELEROMETER, p.accelerometer),
                (SensorKind.GYROSCOPE, p.gyroscope),
            )
            if buffers is not None
        )
    return tuple(SensorKind)


def bridge(cfg: ImuBridgeConfig) -> PhoneBridge:
    c = cfg.covariance
    return PhoneBridge(
        mounting(cfg),
        combine=CombineParams(
            orientation_variance=c.orientation,
            angular_velocity_variance=c.angular_velocity,
            linear_acceleration_variance=c.linear_acceleration,
            max_age_s=cfg.stale_after_s,
            rate_sensor=SensorKind(cfg.rate_sensor),
        ),
        clock=ClockParams(
            bucket_s=cfg.clock.bucket_s,
            window_s=cfg.clock.window_s,
            jump_s=cfg.clock.jump_s,
        ),
        stale_after_s=cfg.stale_after_s,
        sensors=sensors(cfg),
    )
