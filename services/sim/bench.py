"""``mecanav bench sim``: how many simulated seconds the simulator runs per wall second.

``speed_sim_only``: the lab world with its moving person, the robot driven
round the table by a fixed PWM script, every sensor on: lidar ray casting and
Delta-2A frame encoding, MPU6050 samples and DMP packets, phone samples as
HyperIMU lines. Median of three runs of 30 simulated seconds.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from mecanav.benchmark import Metric, Progress

from .config import SimConfig
from .core import Simulation, hyperimu_line
from .worlds import load_world

SIM_SECONDS = 30.0
REPEATS = 3
# (seconds, PWM for wheels 1..4): forward, strafe, turn, forward, reverse.
SCRIPT = (
    (4.0, (90.0, 90.0, 90.0, 90.0)),
    (3.0, (-90.0, 90.0, 90.0, -90.0)),
    (2.0, (-80.0, 80.0, -80.0, 80.0)),
    (4.0, (90.0, 90.0, 90.0, 90.0)),
    (3.0, (-90.0, -90.0, -90.0, -90.0)),
)


def _pwm_at(t_s: float) -> np.ndarray:
    period = sum(d for d, _ in SCRIPT)
    t = t_s % period
    for duration, pwm in SCRIPT:
        if t < duration:
            return np.array(pwm)
        t -= duration
    return np.zeros(4)


def run_once(cfg: SimConfig, seconds: float = SIM_SECONDS) -> float:
    """Simulated seconds per wall second for one run of the lab world."""
    lab = load_world("lab", solid_min=cfg.solid_min)
    sim = Simulation(lab.world, lab.start, cfg)
    sensors = cfg.phone.hyperimu_sensors
    wire_bytes = 0
    steps = round(seconds / sim.dt_s)
    start = time.perf_counter()
    for _ in range(steps):
        out = sim.step(_pwm_at(sim.t_s))
        for frame in out.lidar_frames:
            wire_bytes += len(frame.data)
        if out.mpu is not None:
            wire_bytes += len(sim.mpu.dmp_packet(out.mpu))
        if out.phone is not None:
            line = hyperimu_line(out.phone, sensors, unix_ms=out.stamp_ns // 1_000_000)
            wire_bytes += len(line)
    wall = time.perf_counter() - start
    if wire_bytes == 0:
        raise RuntimeError("bench: the simulation produced no sensor bytes")
    return sim.t_s / wall


def run(progress: Progress) -> dict[str, Metric]:
    cfg = SimConfig()
    speeds = []
    for i in range(REPEATS):
        speeds.append(run_once(cfg))
        progress(f"sim only, run {i + 1}/{REPEATS}: {speeds[-1]:.1f}x real time")
    return {
        "speed_sim_only": Metric(
            value=statistics.median(speeds), unit="x", target=20.0, better="higher"
        )
    }
