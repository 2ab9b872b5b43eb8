"""The fusion EKF: robot_localization's ``ekf_localization_node`` without ROS.

Time is the measurements' own: a measurement is applied at its stamp by
predicting to it and correcting there (``FilterBase::processMeasurement``).
One older than the filter's time rewinds to the last saved state not newer
than it and replays everything after it (robot_localization's
``smooth_lagged_data``), so the result is the one in-order arrival would
have given; one older than the saved history is counted as ``too_old``.
Messages from one input must come in stamp order (differential mode
differences consecutive messages); one that does not is counted as
``out_of_order`` and ignored, as ``ros_filter.cpp`` does.

In two_d_mode the filter runs on the 8 planar members only (see
:mod:`.layout`); z, roll, pitch, their rates and az stay zero with their
initial variance, which is what robot_localization's zero
pseudo-measurements converge to, at a fraction of the cost.

Degrading: with no measurements the state is predicted and its covariance
grows by Q·Δt; a step whose result is not finite is undone and counted in
:attr:`Ekf.numerical_faults`; measurements with NaN/inf are refused, so
:meth:`Ekf.state` never contains NaN.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from enum import Enum

import numpy as np

from mecanav.geometry import quat_from_rpy
from mecanav.se2 import wrap_angle

from ..config import FusionConfig
from .errors import BadPoseError, ConfigError, UnknownSensorError
from .history import Entry, History
from .kalman import Outcome, gated_update, predict_covariance
from .layout import STATE_SIZE, Layout, S
from .measurements import FilterState, Measurement, SensorStatus, SetPose
from .motion import planar_transition, spatial_transition
from .prepare import Input, Part, Preparer

# The input name of the scan odometry's poses (``[fusion.scan_odometry]``,
# mirrored on ``odom/laser``), beside the configured odom0, imu0, … pose0.
SCAN_SENSOR = "laser"


def _covariance_matrix(name: str, values: list[float]) -> np.ndarray:
    """A 15 × 15 matrix from 15 diagonal or 225 row-major entries, PSD."""
    array = np.asarray(values, dtype=float)
    if array.size == STATE_SIZE:
        matrix = np.diag(array)
    elif array.size == STATE_SIZE * STATE_SIZE:
        matrix = array.reshape(STATE_SIZE, STATE_SIZE)
    else:
        raise ConfigError(
            f"{name}: expected {STATE_SIZE} or {STATE_SIZE**2} entries, "
            f"got {array.size}"
        )
    smallest = float(np.linalg.eigvalsh(0.5 * (matrix + matrix.T)).min())
    if smallest < -1e-12:
        raise ConfigError(
            f"{name}: expected a positive semi-definite matrix, "
            f"smallest eigenvalue is {smallest}"
        )
    return matrix


class _Arrival(Enum):
    IN_ORDER = "in order"
    REPLAYED = "replayed"
    TOO_OLD = "too old"


class _Sensor:
    """One configured input: its preparer, queue and counters."""

    def __init__(self, name: str, spec: Input, preparer: Preparer) -> None:
        self.name = name
        self.spec = spec
        self.preparer = preparer
        self.queue: deque[Measurement] = deque()
        self.stamps: deque[int] = deque(maxlen=max(2, spec.queue_size))
        self.last_stamp_ns: int | None = None
        self.received = 0
        self.applied = 0
        self.outliers = 0
        self.invalid = 0
        self.out_of_order = 0
        self.too_old = 0
        self.dropped = 0
        self.replayed = 0


class Ekf:
    """Fuses the inputs of a :class:`~services.fusion.config.FusionConfig`.

    Drive it with :meth:`process` (apply now) or :meth:`enqueue` +
    :meth:`update` (robot_localization's queue-then-integrate cycle at
    ``frequency``); read :meth:`state` and :meth:`sensor_status`.
    """

    def __init__(self, config: FusionConfig) -> None:
        self._config = config
        layout = Layout(config.two_d_mode)
        self._layout = layout
        self._angle_positions = [int(k) for k in layout.angles]
        self._transition = (
            planar_transition if config.two_d_mode else spatial_transition
        )
        members = layout.members
        q = _covariance_matrix(
            "process_noise_covariance", config.process_noise_covariance
        )
        p0 = _covariance_matrix(
            "initial_estimate_covariance", config.initial_estimate_covariance
        )
        self._q = q[np.ix_(members, members)]
        self._p0 = p0[np.ix_(members, members)]
        self._p0_locked = np.diag(np.diag(p0))
        self._timeout_ns = round(config.sensor_timeout * 1e9)
        self._history = History(round(config.history_length_s * 1e9))
        self._sensors: dict[str, _Sensor] = {}
        sections: tuple[tuple[str, Sequence[Input]], ...] = (
            ("odom", config.odom),
            ("imu", config.imu),
            ("twist", config.twist),
            ("pose", config.pose),
        )
        for kind, inputs in sections:
            for index, spec in enumerate(inputs):
                name = f"{kind}{index}"
                preparer = Preparer(
                    name, spec, layout, config.gravitational_acceleration
                )
                self._sensors[name] = _Sensor(name, spec, preparer)
        if config.scan_odometry.enabled:
            spec = config.scan_odometry.as_pose_input()
            preparer = Preparer(
                SCAN_SENSOR, spec, layout, config.gravitational_acceleration
            )
            self._sensors[SCAN_SENSOR] = _Sensor(SCAN_SENSOR, spec, preparer)
        self.numerical_faults = 0
        self.rewinds = 0
        self._reset()

    def _reset(self) -> None:
        self._x = np.zeros(self._layout.size)
        self._p = self._p0.copy()
        self._t_ns = 0
        self._initialized = False
        self._ignore_before_ns: int | None = None
        self._history.clear()

    # ----------------------------------------------------------- inputs

    @property
    def sensors(self) -> dict[str, str]:
        """Input name (``odom0``, ``imu0`` ...) → its key."""
        return {name: s.spec.key for name, s in self._sensors.items()}

    def _sensor(self, name: str) -> _Sensor:
        try:
            return self._sensors[name]
        except KeyError:
            raise UnknownSensorError(
                f"expected one of the configured inputs {sorted(self._sensors)}, "
                f"got a measurement for {name!r}"
            ) from None

    def process(self, measurement: Measurement) -> None:
        """Apply one measurement at its own stamp (rewinding if it is late)."""
        sensor = self._sensor(measurement.sensor)
        sensor.received += 1
        stamp = measurement.stamp_ns
        if sensor.last_stamp_ns is not None and stamp <= sensor.last_stamp_ns:
            sensor.out_of_order += 1
            return
        if self._ignore_before_ns is not None and stamp <= self._ignore_before_ns:
            sensor.too_old += 1
            return
        prepared = sensor.preparer.prepare(measurement, self._orientation_rpy)
        sensor.last_stamp_ns = stamp
        sensor.stamps.append(stamp)
        sensor.invalid += prepared.invalid
        arrivals = {self._insert(sensor, part) for part in prepared.parts}
        sensor.too_old += _Arrival.TOO_OLD in arrivals
        sensor.replayed += _Arrival.REPLAYED in arrivals

    def enqueue(self, measurement: Measurement) -> None:
        """Queue a measurement for the next :meth:`update` (``queue_size``)."""
        sensor = self._sensor(measurement.sensor)
        if len(sensor.queue) >= sensor.spec.queue_size:
            sensor.queue.popleft()
            sensor.dropped += 1
        sensor.queue.append(measurement)

    def update(self, now_ns: int) -> FilterState:
        """One ``frequency`` cycle: integrate the queues in stamp order.

        Then, if nothing newer than ``sensor_timeout`` was applied (or
        ``predict_to_current_time`` is set), predict to ``now_ns``: with
        every sensor quiet the filter keeps predicting, and its covariance
        grows.
        """
        pending: list[Measurement] = []
        for sensor in self._sensors.values():
            pending.extend(sensor.queue)
            sensor.queue.clear()
        pending.sort(key=lambda m: m.stamp_ns)
        for measurement in pending:
            self.process(measurement)
        if self._initialized and (
            self._config.predict_to_current_time
            or now_ns - self._t_ns >= self._timeout_ns
        ):
            self.predict_to(now_ns)
        return self.state()

    def predict_to(self, stamp_ns: int) -> None:
        """Advance the estimate to ``stamp_ns`` without a measurement.

        Earlier stamps (and any call before the first measurement) do
        nothing. The prediction is recorded, so a late measurement replayed
        across it reproduces it.
        """
        if not self._initialized or stamp_ns <= self._t_ns:
            return
        self._predict(stamp_ns)
        self._record(None)

    def set_pose(self, pose: SetPose) -> None:
        """Restart at ``pose`` (robot_localization's ``set_pose``).

        Raises :class:`BadPoseError` (and changes nothing) for a pose or
        covariance of the wrong shape or with NaN/inf.

        Velocities and accelerations restart at zero with their initial
        variance; the history, queues and differential/relative baselines
        are dropped; measurements stamped at or before ``pose.stamp_ns`` are
        ignored from now on.
        """
        pose6 = np.asarray(pose.pose, dtype=float)
        cov6 = np.asarray(pose.covariance, dtype=float)
        if pose6.shape != (6,) or cov6.shape != (6, 6):
            raise BadPoseError(
                f"set_pose: expected a pose of shape (6,) and a covariance of "
                f"shape (6, 6), got {pose6.shape} and {cov6.shape}"
            )
        if not (np.isfinite(pose6).all() and np.isfinite(cov6).all()):
            raise BadPoseError(
                f"set_pose: expected a finite pose and covariance, got {pose6} "
                f"and {cov6.tolist()}"
            )
        self._reset()
        full = np.zeros(STATE_SIZE)
        full[0:6] = pose6
        cov = self._p0_locked.copy()
        cov[0:6, 0:6] = cov6
        members = self._layout.members
        self._x = full[members]
        self._x[self._layout.angles] = wrap_angle(self._x[self._layout.angles])
        p = cov[np.ix_(members, members)]
        self._p = 0.5 * (p + p.T)
        self._t_ns = pose.stamp_ns
        self._initialized = True
        self._ignore_before_ns = pose.stamp_ns
        for sensor in self._sensors.values():
            sensor.preparer.forget()
            sensor.queue.clear()
        self._record(None)

    # ----------------------------------------------------------- filter

    def _orientation_rpy(self) -> np.ndarray:
        position = self._layout.position
        rpy = np.zeros(3)
        for k, member in enumerate((S.ROLL, S.PITCH, S.YAW)):
            if position[member] >= 0:
                rpy[k] = self._x[position[member]]
        return rpy

    def _record(self, event: Part | None) -> None:
        self._history.append(Entry(self._t_ns, event, self._x, self._p))

    def _predict(self, stamp_ns: int) -> None:
        dt_s = (stamp_ns - self._t_ns) * 1e-9
        self._t_ns = stamp_ns
        if dt_s <= 0.0:
            return
        noise = self._q * dt_s
        step = self._transition(self._x, dt_s)
        covariance = predict_covariance(self._p, step.jacobian, noise)
        if math.isfinite(float(step.state.sum()) + float(covariance.sum())):
            self._x = step.state
            self._p = covariance
        else:
            self.numerical_faults += 1
            self._p = self._p + noise

    def _initialize(self, part: Part) -> None:
        # FilterBase::processMeasurement: the first measurement sets the
        # members it measures, value and covariance.
        positions = part.positions
        x = self._x.copy()
        x[positions] = part.measured
        x[self._layout.angles] = wrap_angle(x[self._layout.angles])
        p = self._p.copy()
        p[np.ix_(positions, positions)] = part.covariance
        self._x, self._p = x, p
        self._t_ns = part.stamp_ns
        self._initialized = True

    def _apply(self, sensor: _Sensor | None, part: Part) -> None:
        """Predict to the part's stamp and correct; count if ``sensor``."""
        if part.stamp_ns > self._t_ns:
            self._predict(part.stamp_ns)
        result = gated_update(
            self._x,
            self._p,
            part.positions,
            part.measured,
            part.covariance,
            part.angles,
            part.threshold_sigma,
        )
        if result.outcome is Outcome.APPLIED:
            state = result.state
            for k in self._angle_positions:
                angle = float(state[k])
                if not -math.pi <= angle < math.pi:
                    state[k] = wrap_angle(angle)
            self._x, self._p = state, result.covariance
        if sensor is not None:
            if result.outcome is Outcome.APPLIED:
                sensor.applied += 1
            elif result.outcome is Outcome.OUTLIER:
                sensor.outliers += 1
            else:
                sensor.invalid += 1
        self._record(part)

    def _insert(self, sensor: _Sensor, part: Part) -> _Arrival:
        if not self._initialized:
            self._initialize(part)
            sensor.applied += 1
            self._record(part)
            return _Arrival.IN_ORDER
        if part.stamp_ns >= self._t_ns:
            self._apply(sensor, part)
            return _Arrival.IN_ORDER
        rewind = self._history.rewind(part.stamp_ns)
        if rewind is None:
            return _Arrival.TOO_OLD
        self.rewinds += 1
        base = rewind.base
        self._x, self._p, self._t_ns = base.state, base.covariance, base.stamp_ns
        self._apply(sensor, part)
        for entry in rewind.undone:
            if entry.event is None:
                self._predict(entry.stamp_ns)
                self._record(None)
            else:
                self._apply(None, entry.event)
        return _Arrival.REPLAYED

    # ----------------------------------------------------------- outputs

    @property
    def initialized(self) -> bool:
        return self._initialized

    @property
    def stamp_ns(self) -> int:
        """Time of the current estimate (0 before the first measurement)."""
        return self._t_ns

    def state(self) -> FilterState:
        """The current estimate as robot_localization publishes it."""
        members = self._layout.members
        full = np.zeros(STATE_SIZE)
        full[members] = self._x
        cov = self._p0_locked.copy()
        cov[np.ix_(members, members)] = 0.5 * (self._p + self._p.T)
        rpy = full[3:6].copy()
        return FilterState(
            stamp_ns=self._t_ns,
            initialized=self._initialized,
            position=full[0:3].copy(),
            orientation=quat_from_rpy(*(float(a) for a in rpy)),
            orientation_rpy=rpy,
            linear_velocity=full[6:9].copy(),
            angular_velocity=full[9:12].copy(),
            linear_acceleration=full[12:15].copy(),
            pose_covariance=cov[0:6, 0:6].copy(),
            twist_covariance=cov[6:12, 6:12].copy(),
            state=full,
            covariance=cov,
        )

    def sensor_status(self, now_ns: int | None = None) -> list[SensorStatus]:
        """Per-input diagnostics; ``now_ns`` defaults to the filter's time."""
        now = self._t_ns if now_ns is None else now_ns
        out = []
        for s in self._sensors.values():
            own = s.spec.sensor_timeout
            timeout_ns = self._timeout_ns if own == "filter" else round(own * 1e9)
            stamps = s.stamps
            span_s = (stamps[-1] - stamps[0]) * 1e-9 if len(stamps) >= 2 else 0.0
            out.append(
                SensorStatus(
                    sensor=s.name,
                    key=s.spec.key,
                    last_stamp_ns=s.last_stamp_ns,
                    rate_hz=(len(stamps) - 1) / span_s if span_s > 0.0 else 0.0,
                    timed_out=(
                        s.last_stamp_ns is None or now - s.last_stamp_ns > timeout_ns
                    ),
                    received=s.received,
                    applied=s.applied,
                    outliers=s.outliers,
                    invalid=s.invalid,
                    out_of_order=s.out_of_order,
                    too_old=s.too_old,
                    dropped=s.dropped,
                    replayed=s.replayed,
                )
            )
        return out
