"""Wheel odometry: exact SE(2) integration of wheel travel on closed-form paths."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.base_driver.core.kinematics import MecanumKinematics
from services.base_driver.core.odometry import WheelOdometry
from services.base_driver.core.params import OdometryParams

KIN = MecanumKinematics(0.1, 0.1)
MPC = math.pi * 0.075 / 48_960
DT_NS = 20_000_000  # 50 Hz telemetry


class CountSource:
    """Exact cumulative int32 counts of a robot following body twists (no slip)."""

    def __init__(self) -> None:
        self.travel_m = np.zeros(4)
        self.yaw = 0.0

    def advance(self, vx: float, vy: float, wz: float, dt_s: float) -> list[int]:
        self.travel_m += KIN.inverse(np.array([vx, vy, wz])) * dt_s
        self.yaw += wz * dt_s
        raw = np.floor(self.travel_m / MPC).astype(np.int64)
        return [int((c + 2**31) % 2**32 - 2**31) for c in raw]


def _run(odo, twists, mpu=True, start_counts=0):
    src = CountSource()
    src.travel_m += start_counts * MPC
    odo.update(src.advance(0, 0, 0, 0), 0, 0.0)
    t = 0
    est = None
    for vx, vy, wz in twists:
        t += DT_NS
        counts = src.advance(vx, vy, wz, DT_NS * 1e-9)
        est = odo.update(counts, t, src.yaw if mpu else None)
    return est


def _odometry(heading: str = "mpu") -> WheelOdometry:
    return WheelOdometry(OdometryParams(heading_source=heading), KIN, MPC)


def test_holonomic_square_returns_to_start_within_a_millimetre() -> None:
    """1 m sides at 0.25 m/s, no rotation: +x, +y, −x, −y."""
    side = [(0.25, 0.0, 0.0)] * 200
    path = (
        side
        + [(0.0, 0.25, 0.0)] * 200
        + [(-0.25, 0.0, 0.0)] * 200
        + [(0.0, -0.25, 0.0)] * 200
    )
    est = _run(_odometry(), path)
    assert math.hypot(est.x_m, est.y_m) < 1e-3
    assert est.distance_m == pytest.approx(4.0, abs=2e-3)


def test_square_corner_is_where_the_closed_form_puts_it() -> None:
    est = _run(_odometry(), [(0.25, 0.0, 0.0)] * 200 + [(0.0, 0.25, 0.0)] * 200)
    assert est.x_m == pytest.approx(1.0, abs=1e-3)
    assert est.y_m == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("heading", ["mpu", "encoders"])
def test_driving_a_circle_with_rotation_closes_the_loop(heading: str) -> None:
    """vx = 0.2 m/s, ω = 0.4 rad/s: radius 0.5 m, one turn in 2π/0.4 s.

    The seed's x += vx·dt would end 1.0 m ahead of the start; exact SE(2) ends there.
    """
    steps = round(2 * math.pi / 0.4 / 0.02)
    est = _run(_odometry(heading), [(0.2, 0.0, 0.4)] * steps, mpu=heading == "mpu")
    assert math.hypot(est.x_m, est.y_m) < 0.01


def test_quarter_circle_ends_at_the_closed_form_point() -> None:
    """Quarter turn of radius 0.5 m from the origin heading +x ends at (0.5, 0.5)."""
    steps = round((math.pi / 2) / 0.4 / 0.02)
    est = _run(_odometry(), [(0.2, 0.0, 0.4)] * steps)
    r = 0.5
    theta = steps * 0.02 * 0.4
    assert est.x_m == pytest.approx(r * math.sin(theta), abs=2e-3)
    assert est.y_m == pytest.approx(r * (1 - math.cos(theta)), abs=2e-3)
    assert est.yaw_rad == pytest.approx(theta, abs=1e-6)


def test_counter_wrap_at_int32_is_seamless() -> None:
    est = _run(_odometry(), [(0.5, 0.0, 0.0)] * 50, start_counts=2**31 - 500)
    assert est.x_m == pytest.approx(0.5, abs=1e-3)
    assert est.y_m == pytest.approx(0.0, abs=1e-4)


def test_a_counter_reset_keeps_the_pose_and_is_counted() -> None:
    odo = _odometry()
    est = _run(odo, [(0.5, 0.0, 0.0)] * 50)
    after = odo.update([0, 0, 0, 0], est.stamp_ns + DT_NS, None)
    assert odo.counter_resets == 1
    assert after.x_m == pytest.approx(est.x_m)
    again = odo.update([1000, 1000, 1000, 1000], est.stamp_ns + 2 * DT_NS, None)
    assert again.x_m == pytest.approx(est.x_m + 1000 * MPC)


def test_reset_sets_the_pose_and_clears_covariance() -> None:
    odo = _odometry()
    _run(odo, [(0.5, 0.0, 0.0)] * 10)
    odo.reset(1.0, 2.0, 0.5)
    est = odo.estimate()
    assert (est.x_m, est.y_m, est.yaw_rad) == (1.0, 2.0, 0.5)
    assert not est.covariance.any()


def test_covariance_grows_with_distance() -> None:
    short = _run(_odometry(), [(0.25, 0.0, 0.0)] * 50).covariance
    long = _run(_odometry(), [(0.25, 0.0, 0.0)] * 200).covariance
    assert long[0, 0] > 3.5 * short[0, 0] > 0
    np.testing.assert_allclose(long, long.T)
    assert np.all(np.linalg.eigvalsh(long) >= -1e-15)


def test_covariance_grows_faster_when_wheels_slip() -> None:
    odo_ok, odo_slip = _odometry("encoders"), _odometry("encoders")
    step = round(0.25 * 0.02 / MPC)
    t = 0
    for k in range(1, 51):
        t += DT_NS
        odo_ok.update([k * step] * 4, t)
        # Front-left spins 20 % more than the others: no rigid motion explains it.
        odo_slip.update([int(1.2 * k * step)] + [k * step] * 3, t)
    assert odo_slip.estimate().slip_m > 0.01
    assert odo_ok.estimate().slip_m == pytest.approx(0.0, abs=1e-9)
    assert odo_slip.estimate().covariance[1, 1] > 2 * odo_ok.estimate().covariance[1, 1]


def test_mpu_heading_is_used_when_configured_and_fresh() -> None:
    odo = _odometry("mpu")
    odo.update([0] * 4, 0, 0.3)
    est = odo.update([0] * 4, DT_NS, 0.4)  # rotated by the MPU, wheels still
    assert est.yaw_rad == pytest.approx(0.1)
    assert est.heading_from_mpu
    enc = _odometry("encoders")
    enc.update([0] * 4, 0, 0.3)
    assert enc.update([0] * 4, DT_NS, 0.4).yaw_rad == 0.0


def test_estimate_covariance_is_a_copy() -> None:
    odo = _odometry()
    _run(odo, [(0.5, 0.0, 0.0)] * 5)
    cov = odo.estimate().covariance
    cov[:] = 99.0
    assert odo.estimate().covariance[0, 0] != 99.0


def test_covariance_follows_the_matrix_form_of_the_propagation() -> None:
    """P ← F P Fᵀ + G Q Gᵀ (module docstring), checked step by step with numpy."""
    params = OdometryParams(heading_source="encoders")
    odo = WheelOdometry(params, KIN, MPC)
    n = 2000
    steps = [[n, n, n, n], [-n, n, -n, n], [n, n, n, n]]  # forward, turn, forward
    counts = np.zeros(4, dtype=int)
    odo.update(counts.tolist(), 0)
    p_ref = np.zeros((3, 3))
    t = 0
    for step in steps:
        before = odo.estimate()
        counts = counts + step
        t += DT_NS
        after = odo.update(counts.tolist(), t)
        d = np.array(step) * MPC
        travel = np.abs(d).mean()
        phi = (-d[0] + d[1] - d[2] + d[3]) / (4 * KIN.k_m)
        q_xy = params.xy_var_per_m * travel
        q_yaw = params.yaw_var_per_m * travel + params.yaw_var_per_rad * abs(phi)
        dx_w, dy_w = after.x_m - before.x_m, after.y_m - before.y_m
        f = np.array([[1, 0, -dy_w], [0, 1, dx_w], [0, 0, 1.0]])
        c, s = math.cos(before.yaw_rad), math.sin(before.yaw_rad)
        g = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
        p_ref = f @ p_ref @ f.T + g @ np.diag([q_xy, q_xy, q_yaw]) @ g.T
        np.testing.assert_allclose(after.covariance, p_ref, rtol=1e-9, atol=1e-18)
    assert p_ref[0, 2] != 0.0


def test_rebase_after_a_firmware_restart_ignores_the_count_jump() -> None:
    """Counts restart near zero: even a small jump must not move the pose."""
    odo = _odometry("encoders")
    odo.update([100, 100, 100, 100], 0)
    before = odo.update([600, 600, 600, 600], DT_NS)
    odo.rebase()
    after = odo.update([3, 3, 3, 3], 2 * DT_NS)  # restarted firmware
    assert after.x_m == before.x_m
    moved = odo.update([503, 503, 503, 503], 3 * DT_NS)
    assert moved.x_m == pytest.approx(before.x_m + 500 * MPC)
