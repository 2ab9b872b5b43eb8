"""``mecanav bench base_driver``: per-packet decode + odometry time, CPU at 50 Hz."""

from __future__ import annotations

import math
import statistics
import time

from mecanav.benchmark import Metric, Progress
from mecanav.robot import RobotDescription
from schemas import Quaternion, Vector3
from services.base_driver.config import BaseDriverConfig
from services.base_driver.core.kinematics import MecanumKinematics
from services.base_driver.core.odometry import WheelOdometry
from services.base_driver.core.protocol import Telemetry, encode_frame
from services.base_driver.core.stream import StreamDecoder

RATE_HZ = 50.0
PACKETS = 2_000
REPEATS = 7
CPU_RUN_S = 5.0


def _frames(robot: RobotDescription, n: int) -> list[bytes]:
    """Telemetry frames of the robot driving a 0.5 m radius circle at 0.25 m/s."""
    kin = MecanumKinematics(robot.half_wheelbase_m, robot.half_track_m)
    dt = 1.0 / RATE_HZ
    wheels = kin.inverse([0.25, 0.0, 0.5])
    frames = []
    for i in range(n):
        travel = wheels * (i * dt)
        counts = tuple(int(c) for c in travel / robot.metres_per_count)
        yaw = 0.5 * i * dt
        frames.append(
            encode_frame(
                Telemetry(
                    seq=i,
                    micros=(i * 20_000) & 0xFFFFFFFF,
                    counts=counts,
                    speed_mps=tuple(float(v) for v in wheels),
                    target_mps=tuple(float(v) for v in wheels),
                    pwm=(60, 60, 60, 60),
                    orientation=Quaternion(w=math.cos(yaw / 2), z=math.sin(yaw / 2)),
                    gyro_rad_s=Vector3(z=0.5),
                    accel_mps2=Vector3(z=9.80665),
                    control_period_us=10_000,
                    busy_us_max=120,
                    flags=0,
                    cmd_seq=i & 0xFFFF,
                    rx_bad=0,
                    tx_dropped=0,
                    dmp_status=0,
                )
            )
        )
    return frames


class _Pipeline:
    """What the node does per serial read: decode, yaw, odometry update."""

    def __init__(self, cfg: BaseDriverConfig, robot: RobotDescription) -> None:
        self.decoder = StreamDecoder()
        self.odometry = WheelOdometry(
            cfg.odometry,
            MecanumKinematics(robot.half_wheelbase_m, robot.half_track_m),
            robot.metres_per_count,
        )

    def feed(self, data: bytes) -> None:
        for msg in self.decoder.feed(data):
            if type(msg) is Telemetry:
                q = msg.orientation
                self.odometry.update(
                    msg.counts,
                    msg.micros * 1000,
                    q.yaw,
                )


def packet_us_median(frames: list[bytes], cfg: BaseDriverConfig) -> float:
    """Median over repeats of the mean CPU time per packet, microseconds.

    Process CPU time, not wall time: on a machine shared with other work (CI,
    several stacks on two cores) the wall time counts the slices the scheduler
    gave to others (45-75 µs measured at load 9 for the 15 µs the work takes at
    load 4); on an idle Pi the two agree.
    """
    robot = RobotDescription()
    per_packet = []
    for _ in range(REPEATS):
        pipe = _Pipeline(cfg, robot)
        t0 = time.process_time()
        for frame in frames:
            pipe.feed(frame)
        per_packet.append((time.process_time() - t0) / len(frames) * 1e6)
    return statistics.median(per_packet)


def cpu_percent_at_50hz(frames: list[bytes], cfg: BaseDriverConfig) -> float:
    """Process CPU time / wall time while handling one packet every 20 ms."""
    pipe = _Pipeline(cfg, RobotDescription())
    period = 1.0 / RATE_HZ
    n = min(len(frames), int(CPU_RUN_S * RATE_HZ))
    wall0, cpu0 = time.perf_counter(), time.process_time()
    next_t = wall0
    for frame in frames[:n]:
        pipe.feed(frame)
        next_t += period
        delay = next_t - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
    wall = time.perf_counter() - wall0
    return (time.process_time() - cpu0) / wall * 100.0


def run(progress: Progress) -> dict[str, Metric]:
    cfg = BaseDriverConfig()
    frames = _frames(RobotDescription(), PACKETS)
    progress(f"decode + odometry: {REPEATS} x {PACKETS} telemetry packets")
    us = packet_us_median(frames, cfg)
    progress(f"packet_us_median {us:.1f} us; CPU share over {CPU_RUN_S:.0f} s at 50 Hz")
    cpu = cpu_percent_at_50hz(frames, cfg)
    progress(f"cpu_percent_at_50hz {cpu:.2f} %")
    return {
        "packet_us_median": Metric(value=us, unit="us", target=50, better="lower"),
        "cpu_percent_at_50hz": Metric(
            value=cpu, unit="% of a core", target=3, better="lower"
        ),
    }
