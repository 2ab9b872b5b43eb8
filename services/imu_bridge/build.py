"""Builds the imu_bridge core's objects from an ``ImuBridgeConfig``."""

from __future__ import annotations

from typing import TYPE_CHECKING

from mecanav.robot import Mount, PhoneMount

from .config import ImuBridgeConfig
from .core import ClockParams, CombineParams, Mounting, PhoneBridge, SensorKind

if TYPE_CHECKING:
    from .sources import ImuSource
    from .sources.base import NowNs


def mounting(mount: Mount) -> Mounting:
    """Sensor axes → base_link for a mount of the robot description."""
    return Mounting.from_rpy(mount.roll, mount.pitch, mount.yaw)


def sensors(cfg: ImuBridgeConfig) -> tuple[SensorKind, ...]:
    """The sensors the configured source delivers (watched for staleness)."""
    if cfg.source == "sensorserver":
        return tuple(SensorKind(s) for s in cfg.sensorserver.sensors)
    if cfg.source == "hyperimu":
        known = {k.value for k in SensorKind}
        return tuple(SensorKind(s) for s in cfg.hyperimu.order if s in known)
    if cfg.source == "phyphox":
        return tuple(SensorKind(s) for s in cfg.phyphox.sensors)
    return tuple(SensorKind)


def bridge(cfg: ImuBridgeConfig, phone: PhoneMount) -> PhoneBridge:
    """The phone pipeline for ``cfg``, rotating by the robot's phone mount."""
    c = cfg.covariance
    return PhoneBridge(
        mounting(phone.resolved()),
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
            min_span_s=cfg.clock.min_span_s,
            max_drift_ppm=cfg.clock.max_drift_ppm,
        ),
        stale_after_s=cfg.stale_after_s,
        sensors=sensors(cfg),
    )


def source(cfg: ImuBridgeConfig, now_ns: NowNs) -> ImuSource:
    """The configured phone app's source (``mpu`` is read from Zenoh by the node)."""
    from .core.phyphox import Buffers
    from .sources import (
        HyperImuTcpSource,
        HyperImuUdpSource,
        PhyphoxSource,
        SensorServerSource,
    )

    if cfg.source == "sensorserver":
        s = cfg.sensorserver
        return SensorServerSource(
            s.host,
            s.port,
            [SensorKind(k) for k in s.sensors],
            now_ns=now_ns,
            reconnect_period_s=cfg.reconnect_period_s,
        )
    if cfg.source == "hyperimu":
        h = cfg.hyperimu
        kind = HyperImuUdpSource if h.transport == "udp" else HyperImuTcpSource
        return kind(
            h.bind_host, h.port, h.order, now_ns=now_ns, max_line_bytes=h.max_line_bytes
        )
    if cfg.source == "phyphox":
        p = cfg.phyphox
        buffers = {
            SensorKind(name): Buffers(x=b.x, y=b.y, z=b.z, time=b.time)
            for name in p.sensors
            for b in [getattr(p, name)]
        }
        return PhyphoxSource(
            p.host,
            p.port,
            buffers,
            now_ns=now_ns,
            period_s=p.period_s,
            timeout_s=p.timeout_s,
            reconnect_period_s=cfg.reconnect_period_s,
            start_measurement=p.start_measurement,
        )
    raise ValueError(
        f"imu_bridge source: expected sensorserver, hyperimu or phyphox, "
        f"got {cfg.source!r} (the mpu source is the node's Zenoh subscription)"
    )
