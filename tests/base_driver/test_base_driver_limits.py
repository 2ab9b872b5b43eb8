"""cmd_vel shaping to the seed's limits (0.7 m/s, 1.0 rad/s; 5 m/s², 6 rad/s²)."""

from __future__ import annotations

import math

import pytest

from mecanav.robot import Limits
from services.base_driver.core.kinematics import Twist2D
from services.base_driver.core.limits import CommandTimeout, VelocityLimiter


def test_velocities_are_clamped_to_the_robot_limits() -> None:
    lim = VelocityLimiter(Limits())
    out = Twist2D()
    for _ in range(100):
        out = lim.limit(Twist2D(vx_mps=3.0, vy_mps=-3.0, wz_rad_s=5.0), 0.05)
    assert (out.vx_mps, out.vy_mps, out.wz_rad_s) == (0.7, -0.7, 1.0)


def test_acceleration_is_limited_per_step() -> None:
    lim = VelocityLimiter(Limits())
    out = lim.limit(Twist2D(vx_mps=0.7, wz_rad_s=1.0), 0.02)
    assert out.vx_mps == pytest.approx(5.0 * 0.02)
    assert out.wz_rad_s == pytest.approx(6.0 * 0.02)
    out = lim.limit(Twist2D(vx_mps=0.7, wz_rad_s=1.0), 0.02)
    assert out.vx_mps == pytest.approx(0.2)


def test_deceleration_is_limited_too_and_reset_forgets() -> None:
    lim = VelocityLimiter(Limits())
    for _ in range(50):
        lim.limit(Twist2D(vx_mps=0.7), 0.02)
    assert lim.limit(Twist2D(), 0.02).vx_mps == pytest.approx(0.6)
    lim.reset()
    assert lim.limit(Twist2D(vx_mps=-0.7), 0.02).vx_mps == pytest.approx(-0.1)


def test_non_positive_dt_allows_no_change() -> None:
    lim = VelocityLimiter(Limits())
    assert lim.limit(Twist2D(vx_mps=0.7), -1.0).vx_mps == 0.0


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_command_brakes_and_the_next_is_still_ramped(bad) -> None:
    lim = VelocityLimiter(Limits())
    for _ in range(5):
        lim.limit(Twist2D(vx_mps=0.5), 0.02)  # 0.5 m/s
    out = lim.limit(Twist2D(vx_mps=bad, vy_mps=bad, wz_rad_s=bad), 0.02)
    assert (out.vx_mps, out.vy_mps, out.wz_rad_s) == pytest.approx((0.4, 0.0, 0.0))
    # Before, NaN became the last output and the next command skipped the ramp.
    assert lim.limit(Twist2D(vx_mps=0.7), 0.02).vx_mps == pytest.approx(0.5)


def test_command_timeout_expires_after_half_a_second() -> None:
    t = CommandTimeout(0.5)
    assert t.expired(0)
    t.feed(1_000_000_000)
    assert not t.expired(1_499_999_999)
    assert t.expired(1_500_000_000)
