"""``mecanav bench fusion``: filter throughput, and the lab loop on generated data.

``updates_per_s`` (BENCHMARKS.md) counts messages through :meth:`Ekf.process`
on one core: each is a prediction to its stamp and one correction per
measured part (the default wheel odometry has one part, the phone IMU two),
so ``corrections_per_s`` is reported beside it. Time is this process's CPU
time (``time.process_time``), so the figure is one core's even when other
work shares the machine; medians are over repeated runs of one stream.

The contract's lab-loop metrics (``return_error_fused_m`` ...) need the
simulator driving the lab world; until it is wired here, the same scoring
(:func:`~services.fusion.core.evaluation.lab_loop_errors`) runs on the
generated table loop of :mod:`services.fusion.synthetic` and is reported
under ``synthetic_*`` names, never under the simulator's.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from mecanav.benchmark import Metric, Progress

from .config import FusionConfig
from .core import Ekf
from .core.evaluation import lab_loop_errors
from .synthetic import LoopSpec, lab_loop

_REPEATS = 5
_SEEDS = (0, 1, 2, 3, 4)


def _throughput(progress: Progress) -> dict[str, Metric]:
    loop = lab_loop(np.random.default_rng(0), LoopSpec(laps=1))
    messages = sorted([*loop.wheel_odom, *loop.imu], key=lambda m: m.stamp_ns)
    rates, per_message_us, correction_rates = [], [], []
    for repeat in range(_REPEATS):
        ekf = Ekf(FusionConfig())
        start = time.process_time()
        for message in messages:
            ekf.process(message)
        elapsed = time.process_time() - start
        corrections = sum(s.applied + s.outliers for s in ekf.sensor_status())
        rates.append(len(messages) / elapsed)
        correction_rates.append(corrections / elapsed)
        per_message_us.append(elapsed / len(messages) * 1e6)
        progress(f"throughput run {repeat + 1}/{_REPEATS}: {rates[-1]:.0f} msg/s")
    return {
        "updates_per_s": Metric(
            value=statistics.median(rates), unit="1/s", target=5000, better="higher"
        ),
        "corrections_per_s": Metric(
            value=statistics.median(correction_rates), unit="1/s", better="higher"
        ),
        "update_us_median": Metric(
            value=statistics.median(per_message_us), unit="us", better="lower"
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


def run(progress: Progress) -> dict[str, Metric]:
    """Measure this run; see the module docstring for what each figure is."""
    return {**_throughput(progress), **_synthetic_loop(progress)}
