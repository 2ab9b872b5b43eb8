"""Combining phone sensors into base_link Imus at the gyro's rate, and staleness."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.imu_bridge.core import (
    CombineParams,
    Combiner,
    Mounting,
    PhoneBridge,
    RotationSample,
    SensorKind,
    StaleWatch,
    VectorSample,
)

ACC, GYR = SensorKind.ACCELEROMETER, SensorKind.GYROSCOPE
MS = 1_000_000


def vec(kind: SensorKind, t_ns: int, xyz, receive_ns: int | None = None):
    return VectorSample(
        kind=kind,
        phone_ns=t_ns,
        receive_ns=t_ns if receive_ns is None else receive_ns,
        xyz=np.array(xyz, dtype=float),
    )


def rot(t_ns: int, quat) -> RotationSample:
    return RotationSample(phone_ns=t_ns, receive_ns=t_ns, quat_xyzw=np.array(quat))


def test_one_imu_per_gyro_sample_holding_the_latest_others() -> None:
    combiner = Combiner(Mounting.preset("flat"))
    assert combiner.push(vec(ACC, 0, [0.0, 1.0, 9.8]), 0) is None
    assert combiner.push(rot(0, [0.0, 0.0, 0.0, 1.0]), 0) is None
    imu = combiner.push(vec(GYR, 10 * MS, [0.0, 0.0, 0.2]), 10 * MS)
    assert imu is not None and imu.stamp_ns == 10 * MS
    np.testing.assert_allclose(imu.linear_acceleration, [1.0, 0.0, 9.8])
    np.testing.assert_allclose(imu.angular_velocity, [0.0, 0.0, 0.2])
    s = math.sqrt(0.5)
    np.testing.assert_allclose(imu.orientation_xyzw, [0.0, 0.0, s, s], atol=1e-12)


def test_covariances_are_the_seeds_fixed_values() -> None:
    combiner = Combiner(Mounting.preset("upright"))
    combiner.push(vec(ACC, 0, [0.0, 9.8, 0.0]), 0)
    combiner.push(rot(0, [0.0, 0.0, 0.0, 1.0]), 0)
    imu = combiner.push(vec(GYR, 0, [0.0, 0.0, 0.0]), 0)
    np.testing.assert_allclose(imu.orientation_covariance, np.eye(3) * 0.001)
    np.testing.assert_allclose(imu.angular_velocity_covariance, np.eye(3) * 0.0025)
    np.testing.assert_allclose(imu.linear_acceleration_covariance, np.eye(3) * 0.01)


def test_part_older_than_max_age_is_marked_not_provided() -> None:
    combiner = Combiner(Mounting.preset("flat"), CombineParams(max_age_s=0.5))
    combiner.push(vec(ACC, 0, [0.0, 0.0, 9.8]), 0)
    imu = combiner.push(vec(GYR, 600 * MS, [0.0, 0.0, 0.0]), 600 * MS)
    assert np.isnan(imu.linear_acceleration).all()
    assert imu.linear_acceleration_covariance[0, 0] == -1.0
    assert np.isnan(imu.orientation_xyzw).all()
    assert imu.orientation_covariance[0, 0] == -1.0
    assert imu.angular_velocity_covariance[0, 0] == 0.0025


def test_bridge_takes_a_lines_gyro_after_its_siblings() -> None:
    bridge = PhoneBridge(Mounting.preset("flat"))
    line = [vec(GYR, 0, [0.0, 0.0, 0.1]), vec(ACC, 0, [0.0, 2.0, 9.8])]
    (imu,) = bridge.push(line)
    np.testing.assert_allclose(imu.linear_acceleration, [2.0, 0.0, 9.8])


def test_bridge_stamps_in_robot_time_and_never_goes_backwards() -> None:
    bridge = PhoneBridge(Mounting.preset("flat"))
    offset = 10_000 * MS
    out = []
    for k, delay_ms in enumerate([5, 30, 5, 60, 5]):
        t = k * 20 * MS
        out += bridge.push([vec(GYR, t, [0.0, 0.0, 0.0], t + offset + delay_ms * MS)])
    stamps = [imu.stamp_ns for imu in out]
    assert stamps == sorted(stamps)
    # The least-delayed messages pin the mapping: gyro at t lands on t + offset + 5 ms.
    assert stamps[4] == 80 * MS + offset + 5 * MS


def test_stale_after_half_a_second_is_counted_once() -> None:
    watch = StaleWatch(0.5)
    assert watch.is_stale(0)
    watch.touch(0)
    assert not watch.is_stale(400 * MS)
    assert watch.is_stale(600 * MS) and watch.is_stale(700 * MS)
    assert watch.stale_events == 1
    watch.touch(800 * MS)
    assert not watch.is_stale(900 * MS)
    assert watch.age_s(900 * MS) == pytest.approx(0.1)


def test_bridge_status_reports_which_sensor_went_quiet() -> None:
    bridge = PhoneBridge(Mounting.preset("flat"), sensors=(ACC, GYR))
    bridge.push([vec(ACC, 0, [0, 0, 9.8]), vec(GYR, 0, [0, 0, 0])])
    bridge.push([vec(GYR, 400 * MS, [0, 0, 0])])
    status = bridge.status(700 * MS)
    assert status.stale == {ACC: True, GYR: False}
    assert (status.samples, status.published) == (3, 2)
