"""The perturbations bench slam maps a log under: each does what it says."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.slam.perturb import PERTURBATIONS, LogData
from services.slam.datasets import Odometry
from services.slam.replay import Scan, sick_config


def _log() -> LogData:
    angles = np.radians(np.arange(-90.0, 90.0))
    scans = [Scan(k * 100_000_000, np.full(180, 4.0), angles) for k in range(1000)]
    t = np.arange(1000) * 100_000_000
    xyyaw = np.column_stack([0.05 * np.arange(1000), np.zeros(1000), np.zeros(1000)])
    return LogData(scans, Odometry(t, xyyaw), sick_config())


def _apply(name: str) -> LogData:
    return PERTURBATIONS[name](_log(), np.random.default_rng(1))


def test_the_odometry_is_stamped_late_or_early_by_0_15_s():
    log = _log()
    assert (
        _apply("odometry_late").odometry.stamps_ns - log.odometry.stamps_ns
        == 150_000_000
    ).all()
    assert (
        _apply("odometry_early").odometry.stamps_ns - log.odometry.stamps_ns
        == -150_000_000
    ).all()


def test_noisy_odometry_is_biased_long_and_turning():
    odom = _apply("odometry_noisy").odometry
    travelled = np.hypot(*np.diff(odom.xyyaw[:, :2], axis=0).T).sum()
    assert travelled == pytest.approx(1.02 * 0.05 * 999, rel=0.01)
    # 0.5° per metre of bias over 50 m, give or take the noise.
    assert math.degrees(odom.xyyaw[-1, 2]) == pytest.approx(25.0, abs=5.0)


def test_scans_are_dropped_beams_halved_and_ranges_noisy():
    assert 650 < len(_apply("scans_dropped").scans) < 750
    halved = _apply("beams_halved").scans[0]
    assert len(halved.ranges_m) == len(halved.angles_rad) == 90
    noisy = np.concatenate([s.ranges_m for s in _apply("range_noise").scans])
    assert np.std(noisy - 4.0) == pytest.approx(0.03, rel=0.05)


def test_the_mount_is_wrong_and_the_odometry_can_be_gone():
    laser = _apply("laser_mount_wrong").cfg.laser
    assert (laser.x_m, math.degrees(laser.yaw_rad)) == pytest.approx((0.05, 2.0))
    assert _apply("no_odometry").odometry.at(0) is None
