"""Phone → robot clock: offset and drift under network jitter; reconnects."""

from __future__ import annotations

import numpy as np
import pytest

from services.imu_bridge.core import ClockEstimator, ClockParams

OFFSET_NS = 3_600_000_000_000  # the phone's clock is an hour behind
DRIFT = 50e-6  # and runs 50 ppm slow
MIN_DELAY_NS = 2_000_000


def received(phone_ns: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Robot receive times: true mapping + 2 ms floor + exponential jitter (mean 15 ms),
    with 5 % of messages stuck 200 ms in a Wi-Fi retry."""
    t0 = phone_ns[0]
    delay = MIN_DELAY_NS + rng.exponential(15e6, phone_ns.shape)
    delay[rng.random(phone_ns.shape) < 0.05] += 200e6
    return (phone_ns + OFFSET_NS + DRIFT * (phone_ns - t0) + delay).astype(np.int64)


def test_estimate_converges_on_offset_and_drift_despite_jitter() -> None:
    rng = np.random.default_rng(0)
    phone = 1_700_000_000_000_000_000 + np.arange(0, 60e9, 20e6).astype(np.int64)
    robot = received(phone, rng)
    clock = ClockEstimator(ClockParams(bucket_s=1.0, window_s=30.0))
    for p, r in zip(phone.tolist(), robot.tolist(), strict=True):
        clock.add(p, r)
    fit = clock.estimate()
    assert fit is not None
    assert fit.drift == pytest.approx(DRIFT, abs=5e-6)
    probe = int(phone[-1])
    truth = probe + OFFSET_NS + DRIFT * (probe - phone[0])
    # What remains is the link's smallest delay (2 ms) plus a little.
    assert clock.to_robot_ns(probe) - truth == pytest.approx(MIN_DELAY_NS, abs=1e6)


def test_mapping_error_is_far_below_the_jitter() -> None:
    rng = np.random.default_rng(1)
    phone = np.arange(0, 40e9, 10e6).astype(np.int64)
    robot = received(phone, rng)
    clock = ClockEstimator()
    errors = []
    for p, r in zip(phone.tolist(), robot.tolist(), strict=True):
        clock.add(p, r)
        truth = p + OFFSET_NS + DRIFT * (p - phone[0])
        errors.append(clock.to_robot_ns(p) - truth)
    late = np.abs(np.array(errors[len(errors) // 2 :]) - MIN_DELAY_NS)
    raw_jitter = np.std(robot - phone)
    assert np.median(late) < 1e6 < raw_jitter


def test_first_pair_maps_to_its_own_receive_time() -> None:
    clock = ClockEstimator()
    assert clock.to_robot_ns(5) is None
    clock.add(1000, 5000)
    assert clock.to_robot_ns(1000) == 5000
    assert clock.estimate().drift == 0.0


def test_phone_clock_jumping_back_restarts_the_estimate() -> None:
    clock = ClockEstimator(ClockParams(jump_s=5.0))
    for k in range(10):
        clock.add(
            10_000_000_000 + k * 1_000_000_000, 50_000_000_000 + k * 1_000_000_000
        )
    clock.add(1_000_000_000, 70_000_000_000)  # app restarted: phone clock from 1 s
    assert clock.resets == 1
    assert clock.to_robot_ns(1_000_000_000) == 70_000_000_000


@pytest.mark.parametrize(
    ("offset_ns", "drift"),
    [(0, 0.0), (-5_000_000_000, -200e-6), (123_456_789_000, 300e-6)],
)
def test_offset_and_drift_are_recovered_for_any_sign(offset_ns: int, drift: float):
    """20 Hz for 30 s: each 1 s bucket's least delay of 20 has a ~0.5 ms spread,
    which leaves ~10 ppm of slope noise; the mapping itself stays within 1 ms."""
    rng = np.random.default_rng(2)
    phone = np.arange(0, 30e9, 50e6).astype(np.int64)
    delay = MIN_DELAY_NS + rng.exponential(10e6, phone.shape)
    robot = (phone + offset_ns + drift * phone + delay).astype(np.int64)
    clock = ClockEstimator(ClockParams(window_s=60.0))
    for p, r in zip(phone.tolist(), robot.tolist(), strict=True):
        clock.add(p, r)
    assert clock.estimate().drift == pytest.approx(drift, abs=25e-6)
    probe = 30_000_000_000
    expected = probe + offset_ns + drift * probe + MIN_DELAY_NS
    assert clock.to_robot_ns(probe) == pytest.approx(expected, abs=1e6)


def test_drift_waits_for_a_long_enough_span_of_minima() -> None:
    """Two buckets 1 s apart whose minima differ by 1 ms are jitter, not
    1000 ppm: until 10 s are spanned the drift is 0 and the offset the
    smaller minimum."""
    clock = ClockEstimator(ClockParams(bucket_s=1.0, min_span_s=10.0))
    clock.add(0, 5_000_000)
    clock.add(1_000_000_000, 1_004_000_000)
    fit = clock.estimate()
    assert (fit.drift, fit.offset_ns, fit.buckets) == (0.0, 4_000_000.0, 2)
    assert clock.to_robot_ns(1_500_000_000) == 1_504_000_000


def test_drift_is_held_within_its_bound() -> None:
    """Minima climbing 2000 ppm (a link filling up, not a clock) fit 500 ppm."""
    clock = ClockEstimator(ClockParams(min_span_s=10.0, max_drift_ppm=500.0))
    for k in range(21):
        clock.add(k * 1_000_000_000, k * 1_002_000_000)
    assert clock.estimate().drift == pytest.approx(500e-6)


def test_stamp_maps_a_late_arrival_back_and_never_past_its_receive_time() -> None:
    clock = ClockEstimator()
    assert clock.stamp(0, 7_000_000) == 7_000_000  # the first pair: as received
    # 30 ms late on the link: stamped at its sample time + the 7 ms latency.
    assert clock.stamp(20_000_000, 57_000_000) == 27_000_000
    # Less delayed than any before: the mapping moves, and not past receive.
    assert clock.stamp(40_000_000, 45_000_000) == 45_000_000
