"""Bridges the configured phone app (or the MPU6050) to ``imu/phone`` in base_link.

A phone source runs on its own thread; its sample batches are mapped to
robot time, combined at the gyro's rate, rotated into base_link and
published. Stale sensors, reconnects and bad messages go out on
``status/imu_bridge``, and are never fatal.
"""

from __future__ import annotations

import logging

import numpy as np

from mecanav.config import MecanavConfig
from mecanav.runtime import Node, Sample, Tick
from schemas import Diagnostics, Imu, Quaternion, Vector3

from .build import bridge, mounting, source
from .config import ImuBridgeConfig
from .core import ImuSample, Mounting, PhoneBridge, StaleWatch
from .sources import SourceStats, SourceThread

log = logging.getLogger(__name__)


def run(config: MecanavConfig, node: Node) -> None:
    cfg: ImuBridgeConfig = config.imu_bridge
    if cfg.source == "mpu":
        relay_mpu(config, node)
        return
    phone = bridge(cfg, config.robot.phone)
    with SourceThread(source(cfg, node.clock.now_ns)) as batches:
        next_status_ns = node.clock.now_ns()
        while not node.stopping:
            batch = batches.get(timeout_s=0.1)
            for imu in phone.push(batch or []):
                node.publish(node.keys.imu_phone, imu_message(imu, cfg.output_frame_id))
            now_ns = node.clock.now_ns()
            if now_ns >= next_status_ns:
                next_status_ns = now_ns + int(cfg.status_period_s * 1e9)
                publish_status(node, cfg, phone, batches.source.stats, now_ns)


def relay_mpu(config: MecanavConfig, node: Node) -> None:
    """The MPU6050's ``imu/mpu`` (in its mount's frame) re-published in base_link."""
    cfg: ImuBridgeConfig = config.imu_bridge
    mpu_mounting = mounting(config.robot.imu)
    watch = StaleWatch(cfg.stale_after_s)
    for event in node.inputs(node.keys.imu_mpu, tick_s=cfg.status_period_s):
        match event:
            case Sample(message=Imu() as imu):
                watch.touch(node.clock.now_ns())
                node.publish(node.keys.imu_phone, rotated(imu, mpu_mounting, cfg))
            case Tick(now_ns=now_ns):
                stale = watch.is_stale(now_ns)
                node.publish(
                    node.keys.status("imu_bridge"),
                    Diagnostics(
                        stamp_ns=now_ns,
                        service="imu_bridge",
                        level="stale" if stale else "ok",
                        message="mpu " + ("silent" if stale else "streaming"),
                        values={"stale_events": float(watch.stale_events)},
                    ),
                )


def rotated(imu: Imu, mounting: Mounting, cfg: ImuBridgeConfig) -> Imu:
    """An Imu from its sensor's frame into base_link (as-is if already there)."""
    if imu.frame_id == cfg.output_frame_id:
        return imu
    c_orientation, c_gyro, c_accel = imu.covariances()
    q = imu.orientation
    w, a = imu.angular_velocity, imu.linear_acceleration
    return imu_message(
        ImuSample(
            stamp_ns=imu.stamp_ns,
            orientation_xyzw=mounting.orientation(np.array([q.x, q.y, q.z, q.w])),
            orientation_covariance=c_orientation,
            angular_velocity=mounting.vector(np.array([w.x, w.y, w.z])),
            angular_velocity_covariance=_rotated_covariance(mounting, c_gyro),
            linear_acceleration=mounting.vector(np.array([a.x, a.y, a.z])),
            linear_acceleration_covariance=_rotated_covariance(mounting, c_accel),
        ),
        cfg.output_frame_id,
    )


def _rotated_covariance(mounting: Mounting, c: np.ndarray) -> np.ndarray:
    return c if c[0, 0] < 0 or not np.isfinite(c).all() else mounting.covariance(c)


def imu_message(imu: ImuSample, frame_id: str) -> Imu:
    """The wire message; a part that is not provided is zero with covariance −1."""
    q = imu.orientation_xyzw
    w = np.nan_to_num(imu.angular_velocity)
    a = np.nan_to_num(imu.linear_acceleration)
    return Imu(
        stamp_ns=imu.stamp_ns,
        frame_id=frame_id,
        orientation=(
            Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])
            if np.isfinite(q).all()
            else Quaternion()
        ),
        orientation_covariance=_flat(imu.orientation_covariance),
        angular_velocity=Vector3(x=w[0], y=w[1], z=w[2]),
        angular_velocity_covariance=_flat(imu.angular_velocity_covariance),
        linear_acceleration=Vector3(x=a[0], y=a[1], z=a[2]),
        linear_acceleration_covariance=_flat(imu.linear_acceleration_covariance),
    )


def _flat(c: np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) for v in np.asarray(c).ravel())


def publish_status(
    node: Node,
    cfg: ImuBridgeConfig,
    phone: PhoneBridge,
    stats: SourceStats,
    now_ns: int,
) -> None:
    status = phone.status(now_ns)
    stale = sorted(kind.value for kind, is_stale in status.stale.items() if is_stale)
    clock = status.clock
    node.publish(
        node.keys.status("imu_bridge"),
        Diagnostics(
            stamp_ns=now_ns,
            service="imu_bridge",
            level="stale" if stale else "ok",
            message=(
                f"{cfg.source}: "
                + (f"stale {', '.join(stale)}" if stale else "ok")
                + (f"; {stats.last_error}" if stats.last_error else "")
            ),
            values={
                "connects": float(stats.connects),
                "disconnects": float(stats.disconnects),
                "messages": float(stats.messages),
                "bad_messages": float(stats.bad_messages),
                "ignored_messages": float(stats.ignored_messages),
                "published": float(status.published),
                "stale_events": float(status.stale_events),
                "clock_resets": float(status.clock_resets),
                "clock_offset_s": clock.offset_ns * 1e-9 if clock else float("nan"),
                "clock_drift_ppm": clock.drift * 1e6 if clock else float("nan"),
            },
        ),
    )
