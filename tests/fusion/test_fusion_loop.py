"""The synthetic lab loop: fusion beats wheel odometry round the seed's table.

Target from issue 6 / docs/benchmarks.md: fused return-to-start error ≤ 0.05 m
and ≤ 0.5 × the wheel-only error (the seed measured about 17 cm, thesis
§4.3). The loop is generated (harness.fusion.synthetic), not simulated.
"""

import numpy as np
import pytest

from harness.fusion.evaluation import (
    PlanarPath,
    TruthPath,
    _score,
    lab_loop_errors,
    start_aligned_errors,
    true_heading_return_error,
)
from harness.fusion.synthetic import LoopSpec, lab_loop
from services.fusion.config import FusionConfig
from services.fusion.core import Ekf


@pytest.mark.parametrize("seed", [0, 2])
def test_fused_return_error_is_within_5cm_and_half_the_wheel_error(seed):
    loop = lab_loop(np.random.default_rng(seed))
    errors = lab_loop_errors(loop.truth, loop.wheel_odom, loop.imu)
    assert errors.return_error_fused_m <= 0.05
    assert errors.return_error_ratio <= 0.5
    assert errors.path_rmse_fused_m < errors.path_rmse_wheel_m
    assert errors.messages == len(loop.wheel_odom) + len(loop.imu)


def test_perfect_odometry_scores_zero_error():
    spec = LoopSpec(
        laps=1, wheel_scale_x=0.0, wheel_scale_y=0.0, wheel_scale_yaw=0.0,
        slip_yaw_per_m=0.0, wheel_noise_mps=0.0, wheel_noise_radps=0.0,
    )  # fmt: skip
    loop = lab_loop(np.random.default_rng(0), spec)
    errors = lab_loop_errors(loop.truth, loop.wheel_odom, loop.imu)
    assert errors.return_error_wheel_m < 1e-9
    assert errors.path_rmse_wheel_m < 1e-9


def test_scoring_ignores_the_estimate_frame():
    """An estimate rotated and shifted as a whole scores as the truth does."""
    truth = TruthPath(
        stamp_ns=np.array([0, 10**9, 2 * 10**9, 3 * 10**9]),
        x_m=np.array([0.0, 1.0, 1.0, 0.0]),
        y_m=np.array([0.0, 0.0, 1.0, 0.0]),
        yaw_rad=np.zeros(4),
    )
    c, s = np.cos(1.0), np.sin(1.0)
    xy = np.column_stack([truth.x_m, truth.y_m]) @ np.array([[c, s], [-s, c]]) + 3.0
    score = _score(truth.stamp_ns.astype(float), xy, truth)
    assert score.return_error_m < 1e-12 and score.rmse_m < 1e-12


def test_phone_imu_arriving_late_is_replayed_to_the_in_order_result():
    """IMU over Wi-Fi arrives 40-120 ms after its stamp, in order (one TCP
    stream); odometry on time. The filter starts on the first odometry."""
    rng = np.random.default_rng(3)
    loop = lab_loop(rng, LoopSpec(laps=1))
    first = loop.wheel_odom[0].stamp_ns
    phone = [m for m in loop.imu if m.stamp_ns > first]
    stamps = np.array([m.stamp_ns for m in phone])
    arrive = np.maximum.accumulate(
        stamps + rng.uniform(0.04e9, 0.12e9, len(phone)).astype(np.int64)
    )
    arrivals = [(m.stamp_ns, m) for m in loop.wheel_odom]
    arrivals += [(int(a), m) for m, a in zip(phone, arrive, strict=True)]
    late = Ekf(FusionConfig())
    for _, m in sorted(arrivals, key=lambda a: a[0]):
        late.process(m)
    in_order = Ekf(FusionConfig())
    for m in sorted([*loop.wheel_odom, *phone], key=lambda m: m.stamp_ns):
        in_order.process(m)
    assert late.rewinds > 100
    status = {s.sensor: s for s in late.sensor_status()}
    assert status["imu0"].too_old == 0 and status["imu0"].out_of_order == 0
    np.testing.assert_allclose(
        late.state().state, in_order.state().state, rtol=0, atol=1e-9
    )


def _square_truth() -> TruthPath:
    """Round a 2 × 1 m rectangle from (1, 1) at yaw 0, 1 kHz-ish samples."""
    s = np.linspace(0.0, 6.0, 601)
    x = np.interp(s, [0, 2, 3, 5, 6], [0, 2, 2, 0, 0]) + 1.0
    y = np.interp(s, [0, 2, 3, 5, 6], [0, 0, 1, 1, 0]) + 1.0
    return TruthPath(stamp_ns=s * 1e9, x_m=x, y_m=y, yaw_rad=np.zeros_like(s))


def test_start_aligned_errors_ignore_the_estimates_own_frame():
    """The same path in a frame turned by 0.7 rad and shifted scores zero."""
    truth = _square_truth()
    c, s = np.cos(0.7), np.sin(0.7)
    x, y = truth.x_m - 1.0, truth.y_m - 1.0
    estimate = PlanarPath(
        stamp_ns=truth.stamp_ns,
        x_m=c * x - s * y + 5.0,
        y_m=s * x + c * y - 3.0,
        yaw_rad=np.full_like(x, 0.7),
    )
    errors = start_aligned_errors(estimate, truth, start_ns=0)
    assert errors.return_error_m == pytest.approx(0.0, abs=1e-9)
    assert errors.path_rmse_m == pytest.approx(0.0, abs=1e-9)


def test_start_aligned_errors_of_a_heading_error_at_the_start():
    """A heading 0.01 rad off from the start on turns the whole path: the
    far corner (2, 1) m away is off by 0.01 · √5 m, the return (0 m from the
    start) by nothing; before ``start_ns`` nothing counts."""
    truth = _square_truth()
    c, s = np.cos(0.01), np.sin(0.01)
    x, y = truth.x_m - 1.0, truth.y_m - 1.0
    estimate = PlanarPath(
        stamp_ns=truth.stamp_ns, x_m=c * x - s * y, y_m=s * x + c * y,
        yaw_rad=np.zeros_like(x),
    )  # fmt: skip
    errors = start_aligned_errors(estimate, truth, start_ns=0)
    assert errors.return_error_m == pytest.approx(0.0, abs=1e-9)
    far = np.hypot(2.0, 1.0) * 2 * np.sin(0.005)
    assert 0.2 * far < errors.path_rmse_m < far
    assert errors.samples == truth.stamp_ns.size
    with pytest.raises(ValueError, match="expected estimates after"):
        start_aligned_errors(estimate, truth, start_ns=int(7e9))


def test_heading_error_at_the_return_is_the_estimates_yaw_drift():
    """An estimate whose yaw drifts by 0.02 rad over the loop ends 0.02 rad off."""
    truth = _square_truth()
    estimate = PlanarPath(
        stamp_ns=truth.stamp_ns,
        x_m=truth.x_m,
        y_m=truth.y_m,
        yaw_rad=np.linspace(0.0, 0.02, truth.stamp_ns.size),
    )
    errors = start_aligned_errors(estimate, truth, start_ns=0)
    assert errors.return_heading_error_rad == pytest.approx(0.02, abs=1e-12)


def _straight_truth(yaw_rad: float) -> TruthPath:
    """10 s along the heading ``yaw_rad`` at 0.5 m/s from (1, 2), 100 Hz."""
    t = np.linspace(0.0, 10.0, 1001)
    return TruthPath(
        stamp_ns=t * 1e9,
        x_m=1.0 + 0.5 * t * np.cos(yaw_rad),
        y_m=2.0 + 0.5 * t * np.sin(yaw_rad),
        yaw_rad=np.full_like(t, yaw_rad),
    )


def test_true_heading_return_error_is_zero_for_the_true_velocities():
    truth = _straight_truth(np.pi / 2)
    stamps = np.linspace(0.0, 10e9, 501)
    vx = np.full_like(stamps, 0.5)
    error = true_heading_return_error(stamps, vx, np.zeros_like(vx), truth, 0)
    assert error == pytest.approx(0.0, abs=1e-12)


def test_true_heading_return_error_of_a_sideways_slip():
    """1 cm/s of sideways slip over the 8 s after ``start_ns`` leaves 8 cm."""
    truth = _straight_truth(0.3)
    stamps = np.linspace(0.0, 10e9, 501)
    vx = np.full_like(stamps, 0.5)
    vy = np.full_like(stamps, 0.01)
    error = true_heading_return_error(stamps, vx, vy, truth, int(2e9))
    assert error == pytest.approx(0.08, rel=1e-9)
    with pytest.raises(ValueError, match="expected velocities after"):
        true_heading_return_error(stamps, vx, vy, truth, int(11e9))
