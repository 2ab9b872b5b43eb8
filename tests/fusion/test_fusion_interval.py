"""``interval_twist``: a twist that is a mean since the previous message is
applied at the middle of that interval (wheel odometry's counts over time)."""

import numpy as np
import pytest
from fusion_builders import odom, vector

from services.fusion.config import FusionConfig, OdomInput
from services.fusion.core import Ekf

PERIOD_S = 0.02


def _wheel_only(interval_twist: bool, members=("vx",), differential=False) -> Ekf:
    spec = OdomInput(
        key="odom/wheel",
        config=vector(*members),
        differential=differential,
        interval_twist=interval_twist,
    )
    return Ekf(FusionConfig(odom=[spec], imu=[]))


def test_each_twist_lands_at_the_middle_of_its_interval():
    ekf = _wheel_only(True)
    ekf.process(odom(0.0, twist=(0.1, 0, 0, 0, 0, 0)))
    assert ekf.state().stamp_ns == 0  # no interval yet: at its stamp
    ekf.process(odom(0.02, twist=(0.1, 0, 0, 0, 0, 0)))
    assert ekf.state().stamp_ns == 10_000_000
    ekf.process(odom(0.05, twist=(0.1, 0, 0, 0, 0, 0)))
    assert ekf.state().stamp_ns == 35_000_000


def test_differential_rates_land_at_the_middle_of_their_interval():
    ekf = _wheel_only(True, members=("x",), differential=True)
    for t in (0.0, 0.02, 0.04):
        ekf.process(odom(t, pose=(0.1 * t, 0, 0, 0, 0, 0)))
    assert ekf.state().stamp_ns == 30_000_000
    assert ekf.state().linear_velocity[0] == pytest.approx(0.1, abs=1e-9)


def _accelerating_return_error_m(interval_twist: bool) -> float:
    """From rest at 0.5 m/s² for 2 s, the wheel twist of each 20 ms packet is
    its interval's mean a·(t − Δt/2): how far from a·t²/2 the filter ends."""
    accel, end_s = 0.5, 2.0
    ekf = _wheel_only(interval_twist)
    for k in range(round(end_s / PERIOD_S) + 1):
        t = k * PERIOD_S
        mean_v = accel * max(0.0, t - PERIOD_S / 2)
        ekf.process(odom(t, twist=(mean_v, 0, 0, 0, 0, 0), var=1e-8))
    ekf.predict_to(round(end_s * 1e9))
    return abs(ekf.state().position[0] - 0.5 * accel * end_s**2)


def test_interval_means_integrate_without_the_half_period_lag():
    """Applied at its end, every mean of the ramp is Δt/2 late, which costs
    exactly a·T·Δt/2 = 1 cm of distance; at the middle that part is gone
    (what stays, 0.7 cm, is the filter's own hold between packets)."""
    at_end = _accelerating_return_error_m(False)
    at_middle = _accelerating_return_error_m(True)
    assert at_end - at_middle == pytest.approx(0.5 * 2.0 * PERIOD_S / 2, rel=0.05)
    np.testing.assert_array_less(at_middle, at_end / 2)
