"""``mecanav bench sim``: how many simulated seconds the simulator runs per wall second.

``speed_sim_only``: the lab world with its moving person, the robot driven
round the table by a fixed PWM script, every sensor on: lidar ray casting and
Delta-2A frame encoding, MPU6050 samples and DMP packets, phone samples as
HyperIMU lines, and the firmware host library stepped each step when it is
built (its PWM unused: nobody commands it). In one process, no Zenoh.
Median of three runs of 30 simulated seconds.

``speed_with_drivers``: ``mecanav run sim`` at ``speed = 0`` (as fast as it
can) with base_driver, lidar and imu_bridge as processes on loopback, a
bench node as the Zenoh router sending ``cmd_vel`` every 50 ms of simulated
time; the simulated clock's advance over three windows of 4 wall seconds
(median), once the drivers stream. Progress lines say how much of each
driver's output arrived per simulated second (scans 7/s, odometry 50/s,
phone 50/s when they keep up) and how often the firmware's watchdog tripped.
"""

from __future__ import annotations

import statistics
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from harness.sim_config import DRIVERS, run_config
from harness.stack import Part, Stack, free_port
from mecanav import firmware_host
from mecanav.benchmark import Metric, Progress
from mecanav.runtime import Node
from schemas import Twist, TwistStamped, Vector3
from services.sim.config import SimConfig
from services.sim.core import Simulation, hyperimu_line
from services.sim.firmware import wrap_int32
from services.sim.worlds import load_world

SIM_SECONDS = 30.0
REPEATS = 3
DRIVERS_WALL_S = 4.0
STARTUP_TIMEOUT_S = 60.0
CMD_PERIOD_NS = 50_000_000
# (seconds, vx, wz) in sim time for the driven bench: out, back, turn in place.
CMD_SCRIPT = ((2.0, 0.2, 0.0), (2.0, -0.2, 0.0), (2.0, 0.0, 0.5))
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
    fw = firmware_host.HostFirmware() if firmware_host.library_path().exists() else None
    wire_bytes = 0
    steps = round(seconds / sim.dt_s)
    start = time.perf_counter()
    for _ in range(steps):
        out = sim.step(_pwm_at(sim.t_s))
        for frame in out.lidar_frames:
            wire_bytes += len(frame.data)
        dmp = None if out.mpu is None else sim.mpu.dmp_packet(out.mpu)
        if dmp is not None:
            wire_bytes += len(dmp)
        if fw is not None:
            fw.step(out.stamp_ns // 1000, wrap_int32(out.encoder_counts), dmp)
            wire_bytes += len(fw.take_tx())
        if out.phone is not None:
            line = hyperimu_line(out.phone, sensors, unix_ms=out.stamp_ns // 1_000_000)
            wire_bytes += len(line)
    wall = time.perf_counter() - start
    if fw is not None:
        fw.close()
    if wire_bytes == 0:
        raise RuntimeError("bench: the simulation produced no sensor bytes")
    return sim.t_s / wall


def _command(t_ns: int) -> tuple[float, float]:
    period = sum(d for d, _, _ in CMD_SCRIPT)
    t = (t_ns * 1e-9) % period
    for duration, vx, wz in CMD_SCRIPT:
        if t < duration:
            return vx, wz
        t -= duration
    return 0.0, 0.0


class _Outputs:
    """Counts what the drivers publish (Zenoh threads) between two reads."""

    def __init__(self, node: Node) -> None:
        self._lock = threading.Lock()
        self.counts = {"scan": 0, "odom": 0, "phone": 0, "state": 0, "watchdog": 0}
        for name, topic in (
            ("scan", node.keys.scan),
            ("odom", node.keys.odom_wheel),
            ("phone", node.keys.imu_phone),
            ("state", node.keys.base_state),
        ):
            node.subscribe(topic, lambda m, name=name: self._add(name, m))

    def _add(self, name: str, message) -> None:
        with self._lock:
            self.counts[name] += 1
            if name == "state":
                self.counts["watchdog"] += message.watchdog_tripped

    def take(self) -> dict[str, int]:
        """The counts since the last call."""
        with self._lock:
            counts = dict(self.counts)
            self.counts = dict.fromkeys(counts, 0)
        return counts


def run_with_drivers(progress: Progress, wall_s: float = DRIVERS_WALL_S) -> float:
    """Simulated seconds per wall second of the sim with the drivers attached.

    The median over ``REPEATS`` consecutive windows of ``wall_s`` each.
    """
    with tempfile.TemporaryDirectory(prefix="mecanav-bench-sim-") as tmp:
        run_dir = Path(tmp)
        config = run_config(run_dir, free_port(), speed=0.0)
        parts = [Part(service) for service in ("sim", *DRIVERS)]
        with Stack(
            parts, log_dir=run_dir, config=config, sim_time=True, own_router=True
        ) as stack:
            node = stack.node
            outputs = _Outputs(node)
            stop = threading.Event()
            commands = threading.Thread(
                target=_send_commands, args=(node, stop), daemon=True
            )
            commands.start()
            try:
                _wait_for_streams(outputs, stack)
                speeds = [
                    _window(node, outputs, wall_s, progress, i) for i in range(REPEATS)
                ]
            finally:
                stop.set()
                commands.join(2.0)
    return statistics.median(speeds)


def _wait_for_streams(outputs: _Outputs, stack: Stack) -> None:
    seen = dict.fromkeys(("scan", "odom", "phone"), 0)
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    while not all(seen.values()):
        stack.check()
        if time.monotonic() > deadline:
            raise RuntimeError(f"bench: the drivers did not stream:\n{stack.logs()}")
        for name, n in outputs.take().items():
            if name in seen:
                seen[name] += n
        time.sleep(0.05)


def _window(
    node: Node, outputs: _Outputs, wall_s: float, progress: Progress, index: int
) -> float:
    """One measuring window: the sim clock's advance over ``wall_s``."""
    outputs.take()
    sim0, wall0 = node.clock.now_ns(), time.monotonic()
    time.sleep(wall_s)
    sim1, wall1 = node.clock.now_ns(), time.monotonic()
    got = outputs.take()
    sim_s = (sim1 - sim0) * 1e-9
    rates = ", ".join(f"{k} {got[k] / sim_s:.1f}/s" for k in ("scan", "odom", "phone"))
    watchdog = 100 * got["watchdog"] / max(1, got["state"])
    speed = sim_s / (wall1 - wall0)
    progress(
        f"with drivers, run {index + 1}/{REPEATS}: {speed:.1f}x real time; {rates} "
        f"of simulated time; firmware watchdog tripped in {watchdog:.0f} % of "
        "base/state"
    )
    return speed


def _send_commands(node: Node, stop: threading.Event) -> None:
    """cmd_vel every 50 ms of simulated time, from the script."""
    pub = node.publisher(node.keys.cmd_vel)
    next_ns = node.clock.now_ns()
    while node.clock.sleep_until(next_ns, stop):
        vx, wz = _command(node.clock.now_ns())
        pub.put(TwistStamped(twist=Twist(linear=Vector3(x=vx), angular=Vector3(z=wz))))
        next_ns = node.clock.now_ns() + CMD_PERIOD_NS


def run(progress: Progress) -> dict[str, Metric]:
    cfg = SimConfig()
    speeds = []
    for i in range(REPEATS):
        speeds.append(run_once(cfg))
        progress(f"sim only, run {i + 1}/{REPEATS}: {speeds[-1]:.1f}x real time")
    metrics = {
        "speed_sim_only": Metric(
            value=statistics.median(speeds), unit="x", target=20.0, better="higher"
        )
    }
    if not firmware_host.library_path().exists():
        progress("with drivers: skipped, the firmware host library is not built")
        return metrics
    metrics["speed_with_drivers"] = Metric(
        value=run_with_drivers(progress), unit="x", target=5.0, better="higher"
    )
    return metrics
