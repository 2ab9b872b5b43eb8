"""The Ekf's time handling, gating, input modes and degradation."""

import math

import numpy as np
import pytest
from fusion_builders import imu, odom, pose, vector
from hypothesis import given, settings
from hypothesis import strategies as st

from services.fusion.config import FusionConfig, ImuInput, OdomInput, PoseInput
from services.fusion.core import (
    BadPoseError,
    Ekf,
    ImuMeasurement,
    MeasurementShapeError,
    OdomMeasurement,
    SetPose,
    UnknownSensorError,
)


def _status(ekf, name, now_ns=None):
    return {s.sensor: s for s in ekf.sensor_status(now_ns)}[name]


def test_covariance_grows_while_predicting_and_shrinks_on_update():
    ekf = Ekf(FusionConfig())
    ekf.process(odom(0.0, twist=(0.2, 0, 0, 0, 0, 0)))
    start = np.diag(ekf.state().covariance).copy()
    ekf.predict_to(round(1e9))
    grown = np.diag(ekf.state().covariance).copy()
    kept = [0, 1, 5, 6, 7, 11, 12, 13]
    assert (grown[kept] > start[kept]).all()
    ekf.process(odom(1.0, twist=(0.2, 0, 0, 0, 0, 0)))
    after = np.diag(ekf.state().covariance)
    assert after[6] < grown[6] and after[7] < grown[7] and after[11] < grown[11]


def _stream():
    """Wheel odometry at 50 Hz, phone IMU at 50 Hz (10 ms apart), turning."""
    events = []
    for k in range(1, 150):
        t = 0.02 * k
        events.append(odom(t, twist=(0.3, 0.05 * math.sin(t), 0, 0, 0, 0.4)))
        events.append(imu(t + 0.01, rpy=(0, 0, 0.4 * t + 0.01), gyro=(0, 0, 0.41)))
    return events


def test_late_measurement_replayed_gives_the_state_of_in_order_arrival():
    """IMU samples arrive 70 ms late; publish-time predictions every 20 ms."""
    measurements = _stream()
    predictions = [round((0.02 * k + 0.005) * 1e9) for k in range(1, 150)]

    def run(arrivals):
        ekf = Ekf(FusionConfig())
        for _, item in sorted(arrivals, key=lambda a: a[0]):
            if isinstance(item, int):
                ekf.predict_to(item)
            else:
                ekf.process(item)
        return ekf

    in_order = run(
        [(m.stamp_ns, m) for m in measurements] + [(p, p) for p in predictions]
    )
    late = run(
        [(m.stamp_ns + (70_000_000 if m.sensor == "imu0" else 0), m)
         for m in measurements]
        + [(p, p) for p in predictions]
    )  # fmt: skip
    assert late.rewinds > 0 and _status(late, "imu0").replayed > 0
    assert in_order.rewinds == 0
    a, b = in_order.state(), late.state()
    assert a.stamp_ns == b.stamp_ns
    np.testing.assert_allclose(b.state, a.state, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.covariance, a.covariance, rtol=0, atol=1e-15)


def test_measurement_older_than_the_history_is_counted_and_not_applied():
    ekf = Ekf(FusionConfig(history_length_s=0.5))
    for k in range(101):
        ekf.process(odom(0.02 * k, twist=(0.1, 0, 0, 0, 0, 0)))
    before = ekf.state()
    ekf.process(imu(1.0, rpy=(0, 0, 0.5)))
    assert _status(ekf, "imu0").too_old == 1
    np.testing.assert_array_equal(ekf.state().state, before.state)
    ekf.process(imu(1.7, rpy=(0, 0, 0.01)))  # inside the 0.5 s history
    assert _status(ekf, "imu0").replayed == 1


def test_mahalanobis_threshold_refuses_an_outlier_and_accepts_an_inlier():
    config = FusionConfig(
        imu=[
            ImuInput(
                key="imu/phone", config=vector("yaw"), pose_rejection_threshold=3.0
            )
        ]
    )
    ekf = Ekf(config)
    for k in range(50):
        ekf.process(imu(0.02 * k, rpy=(0, 0, 0.0), var=1e-4))
    settled = ekf.state()
    ekf.process(imu(1.0, rpy=(0, 0, 1.0), var=1e-4))
    status = _status(ekf, "imu0")
    assert status.outliers == 1
    assert ekf.state().orientation_rpy[2] == settled.orientation_rpy[2]
    ekf.process(imu(1.02, rpy=(0, 0, 0.01), var=1e-4))
    assert _status(ekf, "imu0").applied == status.applied + 1
    assert 0.0 < ekf.state().orientation_rpy[2] < 0.01


def _arc_pose(t, x0=5.0, y0=-2.0, yaw0=1.0, v=0.2, w=0.3):
    yaw = yaw0 + w * t
    return (
        x0 + v / w * (math.sin(yaw) - math.sin(yaw0)),
        y0 + v / w * (math.cos(yaw0) - math.cos(yaw)),
        0.0, 0.0, 0.0, yaw,
    )  # fmt: skip


def test_differential_mode_turns_pose_deltas_into_velocities_and_integrates_them():
    config = FusionConfig(
        odom=[
            OdomInput(
                key="odom/wheel", config=vector("x", "y", "yaw"), differential=True
            )
        ],
        imu=[],
    )
    ekf = Ekf(config)
    stamps = [0.02 * k for k in range(251)]
    for t in stamps:
        ekf.process(odom(t, pose=_arc_pose(t), var=1e-3))
    state = ekf.state()
    # The SE(2) logarithm recovers the arc's twist exactly (Δp/Δt would give
    # the chord: vx·(1 − (ωΔt)²/6) and a spurious vy = vx·ωΔt/2).
    assert state.linear_velocity[0] == pytest.approx(0.2, abs=1e-9)
    assert state.linear_velocity[1] == pytest.approx(0.0, abs=1e-9)
    assert state.angular_velocity[2] == pytest.approx(0.3, abs=1e-9)
    # The filter starts at the origin at the second message; its pose is the
    # first-to-last displacement in the first body frame.
    first, last = _arc_pose(stamps[1]), _arc_pose(stamps[-1])
    c, s = math.cos(first[5]), math.sin(first[5])
    dx, dy = last[0] - first[0], last[1] - first[1]
    expected = (c * dx + s * dy, -s * dx + c * dy, last[5] - first[5])
    assert state.position[0] == pytest.approx(expected[0], abs=1e-9)
    assert state.position[1] == pytest.approx(expected[1], abs=1e-9)
    assert state.orientation_rpy[2] == pytest.approx(expected[2], abs=1e-9)


def test_relative_mode_measures_poses_from_the_first_one():
    config = FusionConfig(
        odom=[],
        imu=[],
        pose=[PoseInput(key="pose", config=vector("x", "y", "yaw"), relative=True)],
    )
    ekf = Ekf(config)
    ekf.process(pose(0.0, (3.0, 4.0, 0, 0, 0, math.pi / 2), var=1e-6))
    # 0.5 m ahead of the first pose, which faces +y.
    ekf.process(pose(0.1, (3.0, 4.5, 0, 0, 0, math.pi / 2), var=1e-6))
    state = ekf.state()
    assert state.position[0] == pytest.approx(0.5, abs=1e-3)
    assert state.position[1] == pytest.approx(0.0, abs=1e-3)


def test_sensor_timeout_is_reported_and_the_filter_predicts_alone():
    ekf = Ekf(FusionConfig())
    for k in range(51):
        ekf.process(odom(0.02 * k, twist=(0.2, 0, 0, 0, 0, 0)))
    at_1s = {s.sensor: s for s in ekf.sensor_status(round(1.0e9))}
    assert not at_1s["odom0"].timed_out and at_1s["imu0"].timed_out
    assert at_1s["odom0"].rate_hz == pytest.approx(50.0)
    before = ekf.state()
    after = ekf.update(round(1.5e9))
    assert _status(ekf, "odom0", round(1.5e9)).timed_out
    assert after.stamp_ns == round(1.5e9)
    quiet_s = 1.5 - before.stamp_ns * 1e-9  # the last twist sits mid-packet
    assert after.position[0] == pytest.approx(
        before.position[0] + 0.2 * quiet_s, abs=1e-3
    )
    assert after.pose_covariance[0, 0] > before.pose_covariance[0, 0]


def test_update_integrates_queued_messages_in_stamp_order_and_bounds_queues():
    config = FusionConfig(
        odom=[OdomInput(key="odom/wheel", config=vector("vx"), queue_size=3)]
    )
    ekf = Ekf(config)
    for k in range(5):
        ekf.enqueue(odom(0.02 * k, twist=(0.1 * k, 0, 0, 0, 0, 0)))
    ekf.enqueue(imu(0.005, rpy=(0, 0, 0.1)))
    ekf.update(round(0.09e9))
    odom0, imu0 = _status(ekf, "odom0"), _status(ekf, "imu0")
    assert odom0.dropped == 2 and odom0.received == 3 and odom0.out_of_order == 0
    assert imu0.received == 1 and imu0.replayed == 0


@pytest.mark.parametrize(
    ("selected", "moved"),
    [(("vy",), [7]), (("vx", "vyaw"), [6, 11]), (("vz", "vroll", "vy"), [7])],
)
def test_config_vector_masks_the_fused_members(selected, moved):
    """In two_d_mode vz and vroll are locked even when selected."""
    config = FusionConfig(
        odom=[OdomInput(key="odom/wheel", config=vector(*selected))], imu=[]
    )
    ekf = Ekf(config)
    twist = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    ekf.process(odom(0.0, twist=twist))
    state = ekf.state().state
    for member in range(6, 12):
        expected = twist[member - 6] if member in moved else 0.0
        assert state[member] == pytest.approx(expected)
    assert state[0:6].tolist() == [0.0] * 6


def test_three_d_mode_fuses_and_integrates_vertical_motion():
    config = FusionConfig(
        two_d_mode=False,
        odom=[OdomInput(key="odom/wheel", config=vector("vx", "vz", "vroll"))],
        imu=[],
    )
    ekf = Ekf(config)
    for k in range(51):
        ekf.process(odom(0.02 * k, twist=(0.0, 0, 0.1, 0.2, 0, 0), var=1e-6))
    state = ekf.state()
    assert state.position[2] == pytest.approx(0.1, abs=2e-3)
    assert state.orientation_rpy[0] == pytest.approx(0.2, abs=4e-3)


def test_gravity_is_removed_from_a_tilted_imu():
    """A still IMU pitched 0.2 rad reads Rᵀ·(0, 0, g); removal leaves ~0."""
    tilt = (0.0, 0.2, 0.0)
    g = 9.80665
    reading = (-g * math.sin(0.2), 0.0, g * math.cos(0.2))

    def final_acceleration(remove):
        config = FusionConfig(
            two_d_mode=False,
            odom=[],
            imu=[
                ImuInput(
                    key="imu",
                    config=vector("roll", "pitch", "ax", "ay", "az"),
                    remove_gravitational_acceleration=remove,
                )
            ],
        )
        ekf = Ekf(config)
        for k in range(20):
            ekf.process(imu(0.02 * k, rpy=tilt, accel=reading))
        return ekf.state().linear_acceleration

    np.testing.assert_allclose(final_acceleration(True), 0.0, atol=1e-9)
    assert final_acceleration(False)[2] == pytest.approx(g * math.cos(0.2), abs=1e-3)


# 1e308 and inf inputs overflow inside numpy on purpose; the filter must
# refuse the results, numpy may say so.
@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_a_burst_of_bad_inputs_never_puts_nan_in_the_state():
    rng = np.random.default_rng(0)
    ekf = Ekf(FusionConfig())
    ekf.process(odom(0.0, twist=(0.1, 0, 0, 0, 0, 0)))
    bad = [np.nan, np.inf, -np.inf, 1e308, -1e-3, 0.0]
    stamp = 0.0
    for _ in range(300):
        stamp += 0.01
        twist = rng.normal(size=6)
        twist[rng.integers(6)] = rng.choice(bad)
        cov = np.eye(6) * rng.choice([1e-2, 0.0, -1.0, np.nan, 1e300])
        ekf.process(
            OdomMeasurement(
                sensor="odom0", stamp_ns=round(stamp * 1e9), pose=np.zeros(6),
                pose_covariance=np.eye(6), twist=twist, twist_covariance=cov,
            )
        )  # fmt: skip
        q = rng.choice([np.array([0.0, 0, 0, 0]), np.array([np.nan, 0, 0, 1])])
        ekf.process(
            ImuMeasurement(
                sensor="imu0", stamp_ns=round((stamp + 0.005) * 1e9),
                orientation=q, orientation_covariance=np.eye(3) * 1e-4,
                angular_velocity=np.array([0.0, 0.0, rng.choice(bad)]),
                angular_velocity_covariance=np.eye(3) * rng.choice(bad),
                linear_acceleration=np.zeros(3),
                linear_acceleration_covariance=np.eye(3),
            )
        )  # fmt: skip
        ekf.predict_to(round((stamp + 0.008) * 1e9))
        state = ekf.state()
        assert np.isfinite(state.state).all()
        assert np.isfinite(state.covariance).all()
        np.testing.assert_array_equal(state.covariance, state.covariance.T)
    assert _status(ekf, "odom0").invalid > 0
    assert _status(ekf, "imu0").invalid > 0
    ekf.process(odom(stamp + 1.0, twist=(0.1, 0, 0, 0, 0, 0)))
    assert np.isfinite(ekf.state().state).all()


def test_set_pose_restarts_there_and_ignores_older_messages():
    ekf = Ekf(FusionConfig())
    for k in range(10):
        ekf.process(odom(0.02 * k, twist=(0.5, 0, 0, 0, 0, 0)))
    ekf.set_pose(
        SetPose(
            stamp_ns=round(0.2e9),
            pose=np.array([1.0, 2.0, 0.0, 0.0, 0.0, 0.5]),
            covariance=np.eye(6) * 1e-3,
        )
    )
    state = ekf.state()
    np.testing.assert_allclose(state.position, [1.0, 2.0, 0.0])
    assert state.orientation_rpy[2] == 0.5 and state.linear_velocity[0] == 0.0
    ekf.process(imu(0.19))
    assert _status(ekf, "imu0").too_old == 1


def test_a_bad_set_pose_is_refused_and_changes_nothing():
    ekf = Ekf(FusionConfig())
    ekf.process(odom(0.0, twist=(0.5, 0, 0, 0, 0, 0)))
    before = ekf.state()
    with pytest.raises(BadPoseError, match="finite"):
        ekf.set_pose(SetPose(stamp_ns=1, pose=np.full(6, np.nan), covariance=np.eye(6)))
    with pytest.raises(BadPoseError, match=r"shape \(6,\)"):
        ekf.set_pose(SetPose(stamp_ns=1, pose=np.zeros(3), covariance=np.eye(6)))
    np.testing.assert_array_equal(ekf.state().state, before.state)


def test_same_or_older_stamp_from_one_input_is_out_of_order():
    ekf = Ekf(FusionConfig())
    ekf.process(odom(0.1))
    ekf.process(odom(0.1))
    ekf.process(odom(0.05))
    assert _status(ekf, "odom0").out_of_order == 2


def test_unknown_sensor_wrong_type_and_wrong_shape_raise():
    ekf = Ekf(FusionConfig())
    with pytest.raises(UnknownSensorError, match="odom7"):
        ekf.process(odom(0.0, sensor="odom7"))
    with pytest.raises(UnknownSensorError, match="ImuMeasurement"):
        ekf.process(imu(0.0, sensor="odom0"))
    bad = OdomMeasurement(
        sensor="odom0", stamp_ns=1, pose=np.zeros(6), pose_covariance=np.eye(6),
        twist=np.zeros(3), twist_covariance=np.eye(6),
    )  # fmt: skip
    with pytest.raises(MeasurementShapeError, match=r"shape \(6,\)"):
        ekf.process(bad)


@pytest.mark.parametrize("mode", ["differential", "relative"])
def test_imu_orientation_in_differential_and_relative_modes(mode):
    """A phone turning at 0.5 rad/s from a heading of 2 rad: differential
    fuses the yaw rate, relative the yaw since the first sample."""
    config = FusionConfig(
        odom=[],
        imu=[ImuInput(key="imu/phone", config=vector("yaw"), **{mode: True})],
    )
    ekf = Ekf(config)
    for k in range(101):
        t = 0.02 * k
        ekf.process(imu(t, rpy=(0.0, 0.0, 2.0 + 0.5 * t), var=1e-6))
    state = ekf.state()
    if mode == "differential":
        assert state.angular_velocity[2] == pytest.approx(0.5, abs=1e-6)
        assert state.orientation_rpy[2] == pytest.approx(0.5 * 1.98, abs=1e-3)
    else:
        assert state.orientation_rpy[2] == pytest.approx(0.5 * 2.0, abs=1e-3)


@settings(max_examples=25, deadline=None)
@given(
    steps=st.lists(
        st.tuples(
            st.floats(1e-4, 0.5),  # Δt to the next message [s]
            st.sampled_from(["odom", "imu", "predict"]),
            st.floats(-2.0, 2.0),  # a value to measure
            st.floats(1e-8, 1.0),  # its variance
        ),
        min_size=1,
        max_size=40,
    )
)
def test_covariance_stays_symmetric_positive_semidefinite(steps):
    ekf = Ekf(FusionConfig())
    t = 0.0
    for dt, kind, value, var in steps:
        t += dt
        if kind == "odom":
            ekf.process(odom(t, twist=(value, -value, 0, 0, 0, value), var=var))
        elif kind == "imu":
            ekf.process(imu(t, rpy=(0, 0, value), gyro=(0, 0, value), var=var))
        else:
            ekf.predict_to(round(t * 1e9))
    cov = ekf.state().covariance
    np.testing.assert_array_equal(cov, cov.T)
    assert np.linalg.eigvalsh(cov).min() > -1e-9 * max(1.0, np.abs(cov).max())
    assert np.isfinite(ekf.state().state).all()
