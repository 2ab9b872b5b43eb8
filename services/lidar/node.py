"""Reads the lidar's serial port and publishes one LaserScan per revolution on ``scan``.

Opens the port, finds the baud (the first candidate that yields a valid
frame), then reads, decodes and assembles until the port fails or falls
silent, and starts over after ``reconnect_period_s``. Rotation speed, frame
errors and lost revolutions go out on ``status/lidar`` once a second.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Iterator

import numpy as np
import serial

from mecanav.config import MecanavConfig
from mecanav.geometry import Transform, quat_from_rpy
from mecanav.runtime import Node
from schemas import Diagnostics, LaserScan
from schemas.status import Level

from .build import assembler, model_of
from .config import LidarConfig
from .core import (
    Assembler,
    BaudLock,
    BaudNotFoundError,
    Scan,
    byte_period_ns,
    detect_baud,
    rplidar,
)

log = logging.getLogger(__name__)


def run(config: MecanavConfig, node: Node) -> None:
    cfg: LidarConfig = config.lidar
    mount = config.robot.laser
    node.publish_transform(
        "base_link",
        cfg.frame_id,
        Transform(
            np.array([mount.x, mount.y, mount.z]),
            quat_from_rpy(mount.roll, mount.pitch, mount.yaw),
        ),
        stamp_ns=node.clock.now_ns(),
        static=True,
    )
    scans = assembler(cfg)
    connects = 0
    last_error = ""
    while not node.stopping:
        try:
            with serial.Serial(
                cfg.port, cfg.baud_candidates[0], timeout=cfg.read_timeout_s
            ) as port:
                lock = lock_baud(port, cfg, node)
                connects += 1
                last_error = ""
                log.info("lidar %s on %s at %d baud", cfg.model, cfg.port, lock.baud)
                stream(port, lock, scans, cfg, node, connects)
        except (serial.SerialException, OSError, BaudNotFoundError) as err:
            # Warn once per distinct failure; an unplugged lidar is quiet.
            level = logging.DEBUG if str(err) == last_error else logging.WARNING
            log.log(
                level,
                "lidar on %s: %s; retrying every %.1f s",
                cfg.port,
                err,
                cfg.reconnect_period_s,
            )
            last_error = str(err)
            publish_status(node, "error", last_error, {"connects": connects})
        node.wait(cfg.reconnect_period_s)


def lock_baud(port: serial.Serial, cfg: LidarConfig, node: Node) -> BaudLock:
    """Lock on the first candidate baud whose bytes decode (RPLIDAR: after SCAN)."""
    model = model_of(cfg)

    def read(baud: int) -> Iterator[bytes]:
        port.baudrate = baud
        start_device(port, cfg)
        deadline = time.monotonic() + cfg.detect_timeout_s
        while time.monotonic() < deadline and not node.stopping:
            yield port.read(cfg.read_bytes)

    return detect_baud(
        cfg.baud_candidates,
        read,
        lambda baud: model.make_decoder(byte_period_ns(baud)),
        budget_bytes=cfg.detect_budget_bytes,
    )


def start_device(port: serial.Serial, cfg: LidarConfig) -> None:
    """Spin up and start scanning: the RPLIDAR needs DTR low (A1), PWM (A2), SCAN."""
    port.reset_input_buffer()
    if cfg.model != "rplidar":
        return
    try:
        port.dtr = False
    except OSError as err:  # a pseudo-terminal has no modem lines
        log.debug("cannot set DTR on %s: %s", cfg.port, err)
    port.write(rplidar.stop())
    port.write(rplidar.set_motor_pwm(cfg.rplidar_motor_pwm))
    port.write(rplidar.scan())


def stream(
    port: serial.Serial,
    lock: BaudLock,
    scans: Assembler,
    cfg: LidarConfig,
    node: Node,
    connects: int,
) -> None:
    """Decode and publish until the port fails, falls silent, or the node stops."""
    model = model_of(cfg)
    decoder = lock.decoder
    scans.reset()
    last_frame_ns = next_status_ns = node.clock.now_ns()
    head_speed = math.nan
    while not node.stopping:
        data = port.read(cfg.read_bytes)
        now_ns = node.clock.now_ns()
        frames = decoder.feed(data, now_ns)
        if frames:
            last_frame_ns = now_ns
        elif now_ns - last_frame_ns > cfg.silence_timeout_s * 1e9:
            raise serial.SerialException(
                f"no valid frame for {cfg.silence_timeout_s} s"
            )
        for block in model.to_blocks(frames):
            head_speed = block.speed_rev_s
            if head_speed < cfg.min_speed_rev_s:  # false for nan: not reported
                continue  # a stalled head's beams all point one way
            for scan in scans.push(block):
                node.publish(node.keys.scan, laser_scan(scan, cfg.frame_id))
        if now_ns >= next_status_ns:
            next_status_ns = now_ns + int(cfg.status_period_s * 1e9)
            stalled = head_speed < cfg.min_speed_rev_s
            publish_status(
                node,
                "error" if stalled else "ok",
                f"{cfg.model} at {lock.baud} baud"
                + (f": not spinning ({head_speed:.1f} rev/s)" if stalled else ""),
                figures(lock, scans, connects),
            )


def laser_scan(scan: Scan, frame_id: str) -> LaserScan:
    return LaserScan.from_arrays(
        scan.ranges_m,
        scan.intensities,
        stamp_ns=scan.stamp_ns,
        frame_id=frame_id,
        angle_min=scan.angle_min_rad,
        angle_max=scan.angle_max_rad,
        angle_increment=scan.angle_increment_rad,
        time_increment=scan.time_increment_s,
        scan_time=scan.scan_time_s,
        range_min=scan.range_min_m,
        range_max=scan.range_max_m,
    )


def figures(lock: BaudLock, scans: Assembler, connects: int) -> dict[str, float]:
    d = lock.decoder.stats
    a = scans.stats
    return {
        "baud": lock.baud,
        "connects": connects,
        "speed_rev_s": scans.speed_rev_s,
        "frames": d.frames,
        "bad_bytes": d.bad_bytes,
        "checksum_failures": d.checksum_failures,
        "resyncs": d.resyncs,
        "ignored_frames": d.ignored_frames,
        "revolutions": a.revolutions,
        "incomplete_revolutions": a.incomplete_revolutions,
        "dropped_revolutions": a.dropped_revolutions,
    }


def publish_status(
    node: Node, level: Level, message: str, values: dict[str, float]
) -> None:
    node.publish(
        node.keys.status("lidar"),
        Diagnostics(
            stamp_ns=node.clock.now_ns(),
            service="lidar",
            level=level,
            message=message,
            values={k: float(v) for k, v in values.items()},
        ),
    )
