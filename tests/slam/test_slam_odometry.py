"""The SLAM judges its odometry: a delay fitted from the turns, steps the
scans contradict overruled."""

from __future__ import annotations

import math
from pathlib import Path

import msgspec
import numpy as np
import pytest
from slam_synthetic import cast, room

from mecanav.se2 import Pose2
from services.slam.config import OdometryConfig, SlamConfig
from services.slam.core import Slam
from services.slam.core.delay import OdometryDelay
from services.slam.datasets import Odometry, find_datasets, read_carmen
from services.slam.replay import Scan, feed, sick_config

DATASETS = find_datasets(Path(__file__).resolve().parents[2])
INTEL_LOG = DATASETS / "intel" / "intel.recon.clf.gz"


def heading(t: np.ndarray | float) -> np.ndarray | float:
    """A robot that turns back and forth at up to ~1 rad/s, rad."""
    return 0.6 * np.sin(0.7 * t) + 0.3 * np.sin(1.9 * t + 1.0)


@pytest.mark.parametrize("delay_s", [0.15, -0.1, 0.0])
def test_a_constant_delay_is_fitted_from_the_turns(delay_s):
    """Scans every 0.1 s that measure each heading step to 1 mrad; odometry
    whose stamp is ``delay_s`` late. Looked up at stamp + offset as the
    intakes do, the offset converges on the delay (to 3 ms)."""
    rng = np.random.default_rng(4)
    estimator = OdometryDelay(OdometryConfig())
    previous = None
    for k in range(3000):
        t = 0.1 * k
        odom_yaw = heading(t + estimator.offset_ns * 1e-9 - delay_s)
        step = 0.0 if previous is None else heading(t) - heading(previous)
        estimator.add(round(t * 1e9), float(odom_yaw), step + rng.normal(0, 1e-3))
        previous = t
    assert estimator.estimate is not None
    assert estimator.offset_ns * 1e-9 == pytest.approx(delay_s, abs=0.003)
    assert estimator.estimate.std_s < 0.003


def test_driving_straight_fits_nothing():
    """No change of turn rate, no information: the offset stays 0."""
    estimator = OdometryDelay(OdometryConfig())
    for k in range(1000):
        estimator.add(k * 100_000_000, 0.3, 0.0)
    assert estimator.offset_ns == 0


@pytest.mark.skipif(
    not INTEL_LOG.exists(),
    reason=f"no Intel log at {INTEL_LOG} (shared/datasets beside the repo)",
)
def test_an_odometry_delay_of_0_15_s_in_a_real_log_is_recovered():
    """The first 1500 scans of the Intel lab (its odometry and scans share
    a clock: fitted within a few ms of 0 there) with every odometry stamp
    made 0.15 s late: the delay is recovered within 20 ms."""
    log = read_carmen(INTEL_LOG)
    odometry = log.odometry()
    late = Odometry(odometry.stamps_ns + 150_000_000, odometry.xyyaw)
    slam = Slam(sick_config())
    n = 1500
    scans = (
        Scan(int(log.stamps_ns[i]), log.ranges_m[i], log.angles_rad) for i in range(n)
    )
    feed(slam, scans, late)
    assert slam.odometry_delay is not None
    assert slam.odometry_offset_ns * 1e-9 == pytest.approx(0.15, abs=0.02)


def _room_run(cfg: SlamConfig, stuck: range) -> float:
    """The robot crosses the room turning 3° a scan; its odometry freezes
    for the scans in ``stuck`` and then jumps to the truth. Returns the
    largest heading error of the tracked poses, degrees."""
    angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    slam = Slam(cfg)
    worst = 0.0
    frozen = None
    for k in range(50):
        pose = np.array([-2.013 + 0.04 * k, -0.987 + 0.02 * k, math.radians(3.0 * k)])
        odom = pose - np.array([-2.013, -0.987, 0.0])
        if k in stuck:
            frozen = odom if frozen is None else frozen
            odom = frozen
        got = slam.add_scan(
            k * 140_000_000, cast(room(), pose, angles, 8.0), angles, Pose2(*odom)
        )
        error = math.remainder(got.yaw - (pose[2]), math.tau)
        worst = max(worst, abs(math.degrees(error)))
    return worst


def test_odometry_that_sticks_for_a_while_is_overruled_by_the_scans():
    """Frozen for 8 scans (24° of turn it does not report): judged, the
    scans carry the heading within a degree; trusted, it is lost."""
    cfg = SlamConfig(laser_min_dist=0.13, laser_max_dist=8.0, map_size=256)
    stuck = range(20, 28)
    assert _room_run(cfg, stuck) < 1.0
    trusting = msgspec.structs.replace(cfg, odometry=OdometryConfig(check_steps=False))
    assert _room_run(trusting, stuck) > 5.0
