"""Perturbed logs for ``mecanav bench slam``: what a user's robot does wrong.

Each perturbation takes a log's scans, odometry and config and returns them
changed the way a real robot gets them wrong: an odometry stamped late or
early, noisy and biased odometry, dropped scans, a mis-measured laser mount,
a scanner with half the beams, range noise, no odometry at all. Seeded, so
a benchmark run is repeatable.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import msgspec
import numpy as np

from mecanav.se2 import between, compose
from services.slam.config import LaserMount, SlamConfig
from services.slam.datasets import Odometry
from services.slam.replay import Scan


@dataclass(frozen=True, slots=True)
class LogData:
    """A log held in memory: what :func:`services.slam.replay.map_log` takes."""

    scans: list[Scan]
    odometry: Odometry
    cfg: SlamConfig


Perturbation = Callable[[LogData, np.random.Generator], LogData]


def _retimed(shift_s: float) -> Perturbation:
    def perturb(log: LogData, rng: np.random.Generator) -> LogData:
        odom = log.odometry
        shifted = Odometry(odom.stamps_ns + round(shift_s * 1e9), odom.xyyaw)
        return LogData(log.scans, shifted, log.cfg)

    return perturb


def noisy_odometry(log: LogData, rng: np.random.Generator) -> LogData:
    """Each odometry step 2 % long and turning 0.5° per metre more than it
    did (bias), with 2 % noise in length and 2 % of the turn + 0.2° per
    metre in heading."""
    odom = log.odometry
    if len(odom.stamps_ns) < 2:
        return log
    steps = between(odom.xyyaw[:-1], odom.xyyaw[1:])
    length = np.hypot(steps[:, 0], steps[:, 1])
    scale = 1.02 + rng.normal(0.0, 0.02, len(steps))
    steps[:, :2] *= scale[:, None]
    steps[:, 2] += math.radians(0.5) * length + rng.normal(0.0, 1.0, len(steps)) * (
        0.02 * np.abs(steps[:, 2]) + math.radians(0.2) * length
    )
    poses = [odom.xyyaw[0]]
    for step in steps:
        poses.append(compose(poses[-1], step))
    xyyaw = np.array(poses)
    xyyaw[:, 2] = np.unwrap(xyyaw[:, 2])
    return LogData(log.scans, Odometry(odom.stamps_ns, xyyaw), log.cfg)


def dropped_scans(log: LogData, rng: np.random.Generator) -> LogData:
    """Three scans in ten lost, at random."""
    keep = rng.random(len(log.scans)) >= 0.3
    keep[0] = True
    scans = [s for s, k in zip(log.scans, keep, strict=True) if k]
    return LogData(scans, log.odometry, log.cfg)


def wrong_laser_mount(log: LogData, rng: np.random.Generator) -> LogData:
    """The mount measured 5 cm too far forward and 2° off."""
    m = log.cfg.laser
    wrong = LaserMount(x_m=m.x_m + 0.05, y_m=m.y_m, yaw_rad=m.yaw_rad + math.radians(2))
    return LogData(
        log.scans, log.odometry, msgspec.structs.replace(log.cfg, laser=wrong)
    )


def fewer_beams(log: LogData, rng: np.random.Generator) -> LogData:
    """Every second beam: a scanner of half the angular resolution."""
    scans = [Scan(s.stamp_ns, s.ranges_m[::2], s.angles_rad[::2]) for s in log.scans]
    return LogData(scans, log.odometry, log.cfg)


def range_noise(log: LogData, rng: np.random.Generator) -> LogData:
    """3 cm of Gaussian noise on every range."""
    scans = [
        Scan(
            s.stamp_ns,
            s.ranges_m + rng.normal(0.0, 0.03, s.ranges_m.shape),
            s.angles_rad,
        )
        for s in log.scans
    ]
    return LogData(scans, log.odometry, log.cfg)


def no_odometry(log: LogData, rng: np.random.Generator) -> LogData:
    """The scans alone."""
    return LogData(log.scans, Odometry.none(), log.cfg)


PERTURBATIONS: dict[str, Perturbation] = {
    "odometry_late": _retimed(0.15),
    "odometry_early": _retimed(-0.15),
    "odometry_noisy": noisy_odometry,
    "scans_dropped": dropped_scans,
    "laser_mount_wrong": wrong_laser_mount,
    "beams_halved": fewer_beams,
    "range_noise": range_noise,
    "no_odometry": no_odometry,
}
