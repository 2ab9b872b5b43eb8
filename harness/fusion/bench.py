"""``mecanav bench fusion``: the lab loop in the simulator, and filter throughput.

The contract's lab-loop metrics (docs/benchmarks.md) come from the real stack:
:func:`harness.fusion.lab.run_loop` drives the simulated robot (firmware in
the loop, default slip) three times round the lab's central table and back
to its start, and scores the fused ``odom`` (the stack's config: Appendix D
and the lidar's scan odometry) and the wheel odometry (``odom/wheel``,
wheels + MPU yaw) of that same run against ``sim/truth``, both frames put on
the truth's at the start. ``*_without_lidar_*`` is Appendix D alone: the
run's wheel odometry and phone samples replayed through the same filter
with no scan odometry (:func:`~harness.fusion.lab.replay_without_lidar`).
``scan_no_match_max`` counts the sweeps the matcher could not align in the
worst run (each restarts its chain at the filter's estimate) and
``scan_match_ms_mean`` is the matcher's time per sweep. The loop runs once per
simulator seed of ``LOOP_SEEDS`` (another slip, noise and MPU drift each);
figures are medians over them, ``return_error_ratio`` the median of each
run's fused / wheel, and each run's figures are printed (run to run).
``return_error_true_heading_m`` is the wheel odometry's velocities summed
with the truth's heading: its return error had its heading been perfect,
slip's share, which a better yaw does not remove (not a strict floor for
the fused estimate, whose velocity the gyro and the filter also shape).
``return_heading_error_*_rad`` are |yaw error| back at the start.
The simulator runs at ``LOOP_SIM_SPEED`` × real time; ``loop_sim_speed``
(the slowest run) says what it managed, and ``load_average_1min`` (mean of
the readings at each run's start and end; ``_max`` the highest) how busy
the machine was.

``updates_per_s`` (docs/benchmarks.md) counts messages through :meth:`Ekf.process`
on one core: each is a prediction to its stamp and one correction per
measured part (the default wheel odometry has one part, the phone IMU two),
so ``corrections_per_s`` is reported beside it. The wheel twist lands mid
packet (``interval_twist``), before the phone sample already applied, so
each wheel message rewinds and replays that one. Time is this process's CPU
time (``time.process_time``), so the figure is one core's even when other
work shares the machine; medians are over repeated runs of one stream.

The generated table loop of :mod:`harness.fusion.synthetic`, scored by
:func:`~harness.fusion.evaluation.lab_loop_errors`, is reported under
``synthetic_*`` names beside them.
``updates_per_s_phone_80ms_late`` is the same stream with every phone
sample arriving 80 ms after its stamp, so most of them are replayed.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harness.fusion.evaluation import lab_loop_errors
from harness.fusion.lab import LoopPlan, LoopResult, run_loop
from harness.fusion.synthetic import LoopSpec, lab_loop
from mecanav.benchmark import Metric, Progress
from services.fusion.config import FusionConfig
from services.fusion.core import Ekf, Measurement
from services.fusion.core.scan_odometry import MatchStatus

_REPEATS = 5
_SEEDS = (0, 1, 2, 3, 4)
_PHONE_LATENCY_NS = 80_000_000
LOOP_SIM_SPEED = 1.0
LOOP_LAPS = 3
LOOP_SEEDS = (0, 1)


@dataclass(frozen=True)
class _Rate:
    messages: float
    corrections: float


def _rate(messages: list[Measurement]) -> _Rate:
    ekf = Ekf(FusionConfig())
    start = time.process_time()
    for message in messages:
        ekf.process(message)
    elapsed = time.process_time() - start
    corrections = sum(s.applied + s.outliers for s in ekf.sensor_status())
    return _Rate(messages=len(messages) / elapsed, corrections=corrections / elapsed)


def _throughput(progress: Progress) -> dict[str, Metric]:
    loop = lab_loop(np.random.default_rng(0), LoopSpec(laps=1))
    in_order = sorted([*loop.wheel_odom, *loop.imu], key=lambda m: m.stamp_ns)
    # The phone's samples 80 ms late (Wi-Fi), so most of them rewind and replay.
    late = sorted(
        [(m.stamp_ns, m) for m in loop.wheel_odom]
        + [(m.stamp_ns + _PHONE_LATENCY_NS, m) for m in loop.imu],
        key=lambda pair: pair[0],
    )
    late_messages = [m for _, m in late]
    rates, late_rates = [], []
    for repeat in range(_REPEATS):
        rates.append(_rate(in_order))
        late_rates.append(_rate(late_messages))
        progress(
            f"throughput run {repeat + 1}/{_REPEATS}: {rates[-1].messages:.0f} msg/s,"
            f" {late_rates[-1].messages:.0f} msg/s with the phone late"
        )
    rate = statistics.median(r.messages for r in rates)
    return {
        "updates_per_s": Metric(value=rate, unit="1/s", target=5000, better="higher"),
        "corrections_per_s": Metric(
            value=statistics.median(r.corrections for r in rates),
            unit="1/s",
            better="higher",
        ),
        "update_us_median": Metric(value=1e6 / rate, unit="us", better="lower"),
        "updates_per_s_phone_80ms_late": Metric(
            value=statistics.median(r.messages for r in late_rates),
            unit="1/s",
            better="higher",
        ),
    }


def _synthetic_loop(progress: Progress) -> dict[str, Metric]:
    fused, wheel, ratio, rmse = [], [], [], []
    for seed in _SEEDS:
        loop = lab_loop(np.random.default_rng(seed))
        errors = lab_loop_errors(loop.truth, loop.wheel_odom, loop.imu)
        fused.append(errors.return_error_fused_m)
        wheel.append(errors.return_error_wheel_m)
        ratio.append(errors.return_error_ratio)
        rmse.append(errors.path_rmse_fused_m)
        progress(
            f"synthetic loop seed {seed}: fused {fused[-1]:.3f} m, "
            f"wheel {wheel[-1]:.3f} m"
        )
    return {
        "synthetic_return_error_fused_m": Metric(
            value=statistics.median(fused), unit="m", target=0.05, better="lower"
        ),
        "synthetic_return_error_wheel_m": Metric(
            value=statistics.median(wheel), unit="m"
        ),
        "synthetic_return_error_ratio": Metric(
            value=statistics.median(ratio), unit="", target=0.5, better="lower"
        ),
        "synthetic_path_rmse_fused_m": Metric(
            value=statistics.median(rmse), unit="m", better="lower"
        ),
    }


@dataclass(frozen=True)
class _LoopRun:
    seed: int
    result: LoopResult
    load_start: float
    load_end: float


def _load_1min() -> float:
    return os.getloadavg()[0]


def _sim_loop_run(seed: int, progress: Progress) -> _LoopRun:
    load_start = _load_1min()
    progress(f"lab loop seed {seed}: load average {load_start:.2f} at the start")
    with tempfile.TemporaryDirectory(prefix="mecanav-bench-fusion-") as tmp:
        result = run_loop(
            Path(tmp),
            progress,
            LoopPlan(laps=LOOP_LAPS),
            sim_speed=LOOP_SIM_SPEED,
            seed=seed,
        )
    run = _LoopRun(
        seed=seed, result=result, load_start=load_start, load_end=_load_1min()
    )
    score = result.score
    fused, wheel = score.fused, score.wheel
    progress(
        f"lab loop seed {seed}: {score.path_m:.1f} m in {result.sim_s:.0f} s sim "
        f"time ({result.wall_s:.0f} s wall, load average {run.load_start:.2f} → "
        f"{run.load_end:.2f}); back at the start fused {fused.return_error_m:.3f} m"
        f" ({fused.return_heading_error_rad * 1e3:+.1f} mrad), without the lidar "
        f"{score.without_lidar.return_error_m:.3f} m, wheel "
        f"{wheel.return_error_m:.3f} m ({wheel.return_heading_error_rad * 1e3:+.1f}"
        f" mrad), wheel velocities with the true heading "
        f"{score.true_heading_return_m:.3f} m; scans matched "
        f"{score.scan.get('scan.matched', 0):.0f}, not {_no_match(run):.0f}"
    )
    return run


def _no_match(run: _LoopRun) -> float:
    """Sweeps the matcher could not align (chain starts are not failures)."""
    counts = run.result.score.scan
    return sum(
        counts.get(f"scan.{status.name.lower()}", 0.0)
        for status in MatchStatus
        if status not in (MatchStatus.MATCHED, MatchStatus.CHAIN_START)
    )


def _ratio(run: _LoopRun) -> float:
    fused, wheel = run.result.score.fused, run.result.score.wheel
    if wheel.return_error_m > 0:
        return fused.return_error_m / wheel.return_error_m
    return float("inf")


def _sim_loop(progress: Progress) -> dict[str, Metric]:
    runs = [_sim_loop_run(seed, progress) for seed in LOOP_SEEDS]

    def median(value) -> float:
        return statistics.median(value(run) for run in runs)

    for name, value in (
        ("fused", lambda r: r.result.score.fused.return_error_m),
        ("without the lidar", lambda r: r.result.score.without_lidar.return_error_m),
        ("wheel", lambda r: r.result.score.wheel.return_error_m),
        ("ratio", _ratio),
    ):
        figures = ", ".join(f"{value(run):.3f}" for run in runs)
        progress(f"lab loop run to run, {name}: {figures} (seeds {LOOP_SEEDS})")
    loads = [load for run in runs for load in (run.load_start, run.load_end)]
    return {
        "return_error_fused_m": Metric(
            value=median(lambda r: r.result.score.fused.return_error_m),
            unit="m",
            target=0.05,
            better="lower",
        ),
        "return_error_wheel_m": Metric(
            value=median(lambda r: r.result.score.wheel.return_error_m), unit="m"
        ),
        "return_error_ratio": Metric(
            value=median(_ratio), unit="", target=0.5, better="lower"
        ),
        "path_rmse_fused_m": Metric(
            value=median(lambda r: r.result.score.fused.path_rmse_m),
            unit="m",
            better="lower",
        ),
        "path_rmse_wheel_m": Metric(
            value=median(lambda r: r.result.score.wheel.path_rmse_m), unit="m"
        ),
        "return_error_fused_max_m": Metric(
            value=max(r.result.score.fused.return_error_m for r in runs),
            unit="m",
            better="lower",
        ),
        "return_error_without_lidar_m": Metric(
            value=median(lambda r: r.result.score.without_lidar.return_error_m),
            unit="m",
            better="lower",
        ),
        "return_error_ratio_without_lidar": Metric(
            value=median(
                lambda r: (
                    r.result.score.without_lidar.return_error_m
                    / r.result.score.wheel.return_error_m
                )
            ),
            unit="",
            better="lower",
        ),
        "path_rmse_without_lidar_m": Metric(
            value=median(lambda r: r.result.score.without_lidar.path_rmse_m),
            unit="m",
            better="lower",
        ),
        "scan_no_match_max": Metric(
            value=max(_no_match(r) for r in runs), unit="", better="lower"
        ),
        "scan_match_ms_mean": Metric(
            value=median(lambda r: r.result.score.scan.get("scan.match_ms_mean", 0.0)),
            unit="ms",
            better="lower",
        ),
        "return_error_true_heading_m": Metric(
            value=median(lambda r: r.result.score.true_heading_return_m), unit="m"
        ),
        "return_heading_error_fused_rad": Metric(
            value=median(lambda r: abs(r.result.score.fused.return_heading_error_rad)),
            unit="rad",
            better="lower",
        ),
        "return_heading_error_wheel_rad": Metric(
            value=median(lambda r: abs(r.result.score.wheel.return_heading_error_rad)),
            unit="rad",
        ),
        "loop_path_m": Metric(value=median(lambda r: r.result.score.path_m), unit="m"),
        "loop_sim_speed": Metric(
            value=min(r.result.sim_s / r.result.wall_s for r in runs),
            unit="x",
            better="higher",
        ),
        "load_average_1min": Metric(value=statistics.mean(loads), unit=""),
        "load_average_1min_max": Metric(value=max(loads), unit=""),
    }


def run(progress: Progress) -> dict[str, Metric]:
    """Measure this run; see the module docstring for what each figure is."""
    return {
        **_sim_loop(progress),
        **_throughput(progress),
        **_synthetic_loop(progress),
    }
