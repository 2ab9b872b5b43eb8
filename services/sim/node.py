"""Runs the simulated robot and presents its devices to the drivers on their wires.

The firmware host library drives the wheels, stepped once per simulation
step with the encoder counts and DMP packets; its serial link is a
pseudo-terminal (``[sim.wire] firmware_link``) for ``base_driver``.
Delta-2A bytes go to another (``lidar_link``), phone samples to UDP as
HyperIMU lines (or to Sensor Server WebSocket clients), and the node
publishes ``sim/truth``, ``sim/collisions`` and the simulated ``clock``
that nodes started with ``--sim-time`` follow. A pose on ``sim/teleport``
(map frame) puts the robot there between two steps: a kidnap for AMCL.
Obstacles arriving on ``sim/spawn`` join the world at the next step (the demo
puts boxes in the way after mapping).
"""

from __future__ import annotations

import logging
import queue
import time
import uuid

import numpy as np

from mecanav.config import MecanavConfig
from mecanav.firmware_host import LibraryNotBuilt
from mecanav.runtime import Node
from mecanav.se2 import Pose2
from schemas import Clock, Collision, Odometry, Pose2D, PoseStamped, SpawnObstacle
from schemas.geometry import (
    Pose,
    PoseWithCovariance,
    Twist,
    TwistWithCovariance,
    Vector3,
)

from .config import SimConfig
from .core import (
    Box,
    Circle,
    CollisionEvent,
    CommandError,
    ImuSample,
    Simulation,
    StepOutput,
    WorldError,
    hyperimu_line,
)
from .firmware import FirmwareLoop
from .wire import Pacer, SensorServerPhone, SerialPty, UdpSender
from .worlds import load_world

log = logging.getLogger(__name__)


def truth_message(out: StepOutput) -> Odometry:
    """The true pose (map frame) and body twist of one step."""
    p, t = out.pose, out.twist
    return Odometry(
        stamp_ns=out.stamp_ns,
        frame_id="map",
        child_frame_id="base_link",
        pose=PoseWithCovariance(pose=Pose.planar(p.x, p.y, p.yaw)),
        twist=TwistWithCovariance(
            twist=Twist(linear=Vector3(x=t.vx, y=t.vy), angular=Vector3(z=t.wz))
        ),
    )


def collision_message(event: CollisionEvent) -> Collision:
    p = event.pose
    return Collision(
        stamp_ns=event.stamp_ns,
        frame_id="map",
        pose=Pose2D(x=p.x, y=p.y, yaw=p.yaw),
        obstacle=f"{event.kind} {event.index}",
        robot_speed_m_s=event.robot_speed_m_s,
    )


MAX_SPAWN_M = 1.0e4  # an obstacle's centre from the world's origin
MAX_SPAWN_SIZE_M = 100.0


def obstacle(message: SpawnObstacle) -> Box | Circle:
    """The world obstacle a ``sim/spawn`` message describes."""
    m = message
    if max(abs(m.x), abs(m.y)) > MAX_SPAWN_M:
        raise WorldError(
            f"sim/spawn: expected a centre within ±{MAX_SPAWN_M:g} m, "
            f"got ({m.x}, {m.y})"
        )
    sizes = (m.length_m, m.width_m) if m.shape == "box" else (m.radius_m,)
    if m.shape in ("box", "circle") and all(0 < v <= MAX_SPAWN_SIZE_M for v in sizes):
        if m.shape == "box":
            return Box(x=m.x, y=m.y, length_m=m.length_m, width_m=m.width_m, yaw=m.yaw)
        return Circle(x=m.x, y=m.y, radius_m=m.radius_m)
    raise WorldError(
        "sim/spawn: expected a box with 0 < length_m, width_m <= "
        f"{MAX_SPAWN_SIZE_M:g} or a circle with 0 < radius_m <= "
        f"{MAX_SPAWN_SIZE_M:g}, got shape {m.shape[:20]!r} ({m.length_m}, "
        f"{m.width_m}, {m.radius_m})"
    )


def _spawn(sim: Simulation, spawned: queue.SimpleQueue) -> None:
    """Add the obstacles that arrived on ``sim/spawn`` since the last step."""
    while not spawned.empty():
        message = spawned.get()
        try:
            sim.world.add(obstacle(message))
        except WorldError as err:
            log.warning("%s", err)
            continue
        log.info("spawned a %s at (%.2f, %.2f)", message.shape, message.x, message.y)


def _phone(cfg: SimConfig) -> UdpSender | SensorServerPhone:
    """The phone app's end: HyperIMU streams UDP, Sensor Server serves WebSockets."""
    wire = cfg.wire
    if cfg.phone.source == "sensorserver":
        return SensorServerPhone(wire.sensorserver_host, wire.sensorserver_port)
    return UdpSender(wire.phone_host, wire.phone_port)


def _send_phone(
    phone: UdpSender | SensorServerPhone,
    sample: ImuSample,
    cfg: SimConfig,
    unix_start_ms: int,
) -> None:
    """One phone sample as the app sends it; HyperIMU stamps are the phone's
    Unix clock, which starts at the sim's start and runs with simulated time."""
    if isinstance(phone, SensorServerPhone):
        phone.send(sample, timestamp_ns=sample.stamp_ns)
        return
    unix_ms = unix_start_ms + sample.stamp_ns // 1_000_000
    phone.send(
        hyperimu_line(
            sample,
            cfg.phone.hyperimu_sensors,
            unix_ms=unix_ms if cfg.phone.hyperimu_timestamp else None,
            line_end=cfg.phone.hyperimu_line_end,
        )
    )


def _teleport(sim: Simulation, requests: queue.SimpleQueue[PoseStamped]) -> None:
    """Apply the teleport requests that came since the last step."""
    while not requests.empty():
        msg = requests.get_nowait()
        if msg.frame_id not in ("", "map"):
            log.warning("teleport refused: expected frame 'map', got %r", msg.frame_id)
            continue
        p = msg.pose.to_2d()
        try:
            sim.teleport(Pose2(x=p.x, y=p.y, yaw=p.yaw))
            log.info("teleported to (%.2f, %.2f, %.2f)", p.x, p.y, p.yaw)
        except CommandError as err:
            log.warning("teleport refused: %s", err)


def run(config: MecanavConfig, node: Node) -> None:
    cfg = config.sim
    wire = cfg.wire
    loaded = load_world(cfg.world, solid_min=cfg.solid_min)
    sim = Simulation(loaded.world, loaded.start, cfg, robot=config.robot)
    keys = node.keys
    truth_every = max(1, round(1.0 / (wire.truth_rate_hz * sim.dt_s)))
    clock_every = max(1, round(1.0 / (wire.clock_rate_hz * sim.dt_s)))
    pwm = np.zeros(4)
    teleports: queue.SimpleQueue[PoseStamped] = queue.SimpleQueue()
    node.subscribe(keys.sim_teleport, teleports.put)
    unix_start_ms = time.time_ns() // 1_000_000
    # Followers reset their clocks when this changes (a restarted simulator).
    run_id = uuid.uuid4().hex
    spawned: queue.SimpleQueue = queue.SimpleQueue()
    node.subscribe(keys.sim_spawn, spawned.put)
    try:
        firmware = FirmwareLoop(wire.firmware_link)
    except LibraryNotBuilt as err:
        log.error("%s: the simulator runs the real firmware", err)
        raise SystemExit(2) from err
    with (
        firmware,
        SerialPty(wire.lidar_link) as lidar,
        _phone(cfg) as phone,
    ):
        log.info(
            "world %s at %s; firmware on %s (%s), lidar on %s (%s); phone as %s; %s",
            loaded.name,
            loaded.start,
            wire.firmware_link,
            firmware.slave_name,
            wire.lidar_link,
            lidar.slave_name,
            cfg.phone.source,
            f"{cfg.speed:.1f}x real time" if cfg.speed else "as fast as possible",
        )
        pacer = Pacer(cfg.speed, wire.lag_warning_s)
        step = 0
        while not node.stopping:
            _teleport(sim, teleports)
            _spawn(sim, spawned)
            out = sim.step(pwm)
            step += 1
            dmp = None if out.mpu is None else sim.mpu.dmp_packet(out.mpu)
            pwm = firmware.step(out.stamp_ns, out.encoder_counts, dmp)
            if out.lidar_frames:
                lidar.write(b"".join(frame.data for frame in out.lidar_frames))
            if out.phone is not None:
                _send_phone(phone, out.phone, cfg, unix_start_ms)
            if out.collision is not None:
                log.info("collision with %s", out.collision.kind)
                node.publish(keys.sim_collisions, collision_message(out.collision))
            if step % truth_every == 0:
                node.publish(keys.sim_truth, truth_message(out))
            if step % clock_every == 0:
                node.publish(
                    keys.clock,
                    Clock(stamp_ns=out.stamp_ns, speed=cfg.speed, run_id=run_id),
                )
            delay_s = pacer.delay_s(sim.t_s)
            if delay_s > 0 and node.wait(delay_s):
                break
        log.info(
            "stopped at %.1f s of simulated time, %.1fx real time on average",
            sim.t_s,
            pacer.achieved(sim.t_s),
        )
        if lidar.dropped_bytes or firmware.pty.dropped_bytes:
            log.info(
                "bytes dropped with no reader: lidar %d, firmware %d",
                lidar.dropped_bytes,
                firmware.pty.dropped_bytes,
            )
