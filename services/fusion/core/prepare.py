"""Turn one sensor message into the parts the filter corrects with.

This is robot_localization's ``RosFilter::prepare{Pose,Twist,Acceleration}``
(``ros_filter.cpp``) without tf: a message is split into parts that are
gated and applied separately — an odometry message into pose and twist, an
IMU message into orientation, angular velocity and linear acceleration —
each keeping only the members its 15-boolean config vector selects (and, in
two_d_mode, the planar ones). Per input:

- ``differential``: the pose delta between consecutive messages,
  ``T_prev⁻¹·T_cur``, over their Δt becomes a body-frame twist measurement
  of the selected members' rates (ros_filter.cpp step 7). robot_localization
  divides the delta by Δt, which measures the chord of an arc; in
  two_d_mode the SE(2) logarithm is used instead, ``v = V(Δψ)⁻¹·Δp/Δt``
  with ``V(θ)⁻¹ = iθ/(e^{iθ} − 1)`` in complex notation, exact for a
  constant body twist. The covariance is robot_localization's
  ``(Σ_cur + Σ_prev)·Δt``: a heuristic (a velocity variance would be
  Σ_Δ/Δt²), kept so ported configs weigh their inputs as they did.
- ``relative``: poses are taken relative to the input's first pose,
  ``T_first⁻¹·T_cur`` (step 7g).
- ``interval_twist`` (ours, not robot_localization's): the twist, and the
  rates differential mode derives, are means over the interval since the
  input's previous message (wheel odometry: counts over the counts' time),
  so they are applied at that interval's middle, where such a mean is the
  velocity to second order, not at its end (half a period late: on a robot
  that turns while it drives, a heading error of ω·Δt/2 on every step).
- ``remove_gravitational_acceleration``: ``a − Rᵀ·(0, 0, g)`` with R the
  IMU's own orientation, or the filter's when the IMU reports none.

Measurement covariances are sanitised as ``ekf.cpp`` does: negative
variances take their absolute value, variances below 1e-9 become 1e-9.
Parts with NaN/inf in a used value or covariance are refused (counted as
``invalid``), not partly applied.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mecanav.geometry import matrix_to_rpy, quat_to_matrix, rpy_to_matrix

from ..config import ImuInput, OdomInput, PoseInput, TwistInput
from .errors import MeasurementShapeError, UnknownSensorError
from .layout import Layout, S
from .measurements import (
    ImuMeasurement,
    Measurement,
    OdomMeasurement,
    PoseMeasurement,
    TwistMeasurement,
)

# ekf.cpp, Ekf::correct: "no measurement can be completely without error".
_MIN_VARIANCE = 1e-9

Input = OdomInput | ImuInput | TwistInput | PoseInput


@dataclass(frozen=True, slots=True)
class Part:
    """One gated correction: z and R for some members of the filter state.

    ``positions`` index the filter's (possibly planar) state; ``angles``
    marks which of them are angles whose innovation wraps (``None``: none).
    """

    sensor: str
    stamp_ns: int
    positions: np.ndarray
    measured: np.ndarray
    covariance: np.ndarray
    angles: np.ndarray | None
    threshold_sigma: float


@dataclass(slots=True)
class Prepared:
    """The parts of one message, and how many parts had to be refused."""

    parts: list[Part] = field(default_factory=list)
    invalid: int = 0


@dataclass(slots=True)
class _Pose:
    rotation: np.ndarray
    position: np.ndarray
    covariance: np.ndarray
    stamp_ns: int


class _Selection:
    """Members of one part kept by the config vector and the layout."""

    __slots__ = ("local", "positions", "angles", "members")

    def __init__(self, config: list[bool], members: range, layout: Layout) -> None:
        kept = [m for m in members if config[m] and layout.kept(m)]
        first = members.start
        self.members = np.array(kept, dtype=np.intp)
        self.local = np.array([m - first for m in kept], dtype=np.intp)
        self.positions = np.array([layout.position[m] for m in kept], dtype=np.intp)
        angles = np.array([m in (S.ROLL, S.PITCH, S.YAW) for m in kept], dtype=bool)
        self.angles = angles if angles.any() else None

    def __bool__(self) -> bool:
        return len(self.members) > 0


def _vector(value: object, size: int, what: str, sensor: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != (size,):
        raise MeasurementShapeError(
            f"{sensor}: expected {what} of shape ({size},), got {array.shape}"
        )
    return array


def _matrix(value: object, size: int, what: str, sensor: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != (size, size):
        raise MeasurementShapeError(
            f"{sensor}: expected {what} of shape ({size}, {size}), got {array.shape}"
        )
    return array


def _sanitised(covariance: np.ndarray) -> np.ndarray:
    """Variances made usable (``ekf.cpp``); a fresh array either way."""
    diagonal = np.diagonal(covariance)
    if float(diagonal.min()) >= _MIN_VARIANCE:
        return covariance
    r = covariance.copy()
    np.fill_diagonal(r, np.maximum(np.abs(diagonal), _MIN_VARIANCE))
    return r


class Preparer:
    """Prepares the messages of one input section (holds its pose memory).

    Parameters
    ----------
    sensor
        The input's name, ``odom0``, ``imu1`` ...
    spec
        Its config section.
    layout
        The filter's state layout (two_d_mode or not).
    gravity_mps2
        ``gravitational_acceleration`` [m/s²].
    """

    def __init__(
        self, sensor: str, spec: Input, layout: Layout, gravity_mps2: float
    ) -> None:
        self.sensor = sensor
        self.spec = spec
        self._gravity = gravity_mps2
        config = list(spec.config)
        if isinstance(spec, ImuInput):
            # An IMU measures no position or linear velocity (ros_filter.cpp,
            # imuCallback, clears those members of its update vector).
            for member in (S.X, S.Y, S.Z, S.VX, S.VY, S.VZ):
                config[member] = False
        if spec.differential:
            # Pose members turn into the matching rates (ros_filter.cpp 7d).
            shifted = [False] * 6 + list(config[0:6]) + [False] * 3
            self._pose = _Selection(shifted, range(6, 12), layout)
        else:
            self._pose = _Selection(config, range(0, 6), layout)
        self._twist = _Selection(config, range(6, 12), layout)
        self._accel = _Selection(config, range(12, 15), layout)
        self._planar = layout.size < 15
        self._previous: _Pose | None = None
        self._first: _Pose | None = None
        self._last_stamp_ns: int | None = None
        self._twist_stamp_ns = 0

    def forget(self) -> None:
        """Drop the differential and relative memory (after set_pose)."""
        self._previous = None
        self._first = None
        self._last_stamp_ns = None

    def _rates_stamp(self, start_ns: int | None, end_ns: int) -> int:
        """Where rates measured over ``start_ns``..``end_ns`` are applied."""
        if self.spec.interval_twist and start_ns is not None:
            return (start_ns + end_ns) // 2
        return end_ns

    def prepare(
        self, message: Measurement, orientation_rpy: Callable[[], np.ndarray]
    ) -> Prepared:
        """Split ``message`` into parts.

        ``orientation_rpy`` gives the filter's roll, pitch, yaw [rad]; it is
        asked only to remove gravity from an IMU that reports no orientation.
        """
        out = Prepared()
        spec = self.spec
        self._twist_stamp_ns = self._rates_stamp(self._last_stamp_ns, message.stamp_ns)
        self._last_stamp_ns = message.stamp_ns
        match message:
            case OdomMeasurement() if isinstance(spec, OdomInput):
                self._pose_part(out, message, spec.pose_rejection_threshold)
                self._twist_part(out, message, spec.twist_rejection_threshold)
            case PoseMeasurement() if isinstance(spec, PoseInput):
                self._pose_part(out, message, spec.pose_rejection_threshold)
            case TwistMeasurement() if isinstance(spec, TwistInput):
                self._twist_part(out, message, spec.twist_rejection_threshold)
            case ImuMeasurement() if isinstance(spec, ImuInput):
                self._imu_parts(out, message, spec, orientation_rpy)
            case _:
                raise UnknownSensorError(
                    f"{self.sensor}: expected a measurement for a "
                    f"{type(spec).__name__}, got {type(message).__name__}"
                )
        return out

    def _vector_part(
        self,
        out: Prepared,
        message: Measurement,
        selection: _Selection,
        values: object,
        covariance: object,
        size: int,
        threshold: float,
        stamp_ns: int | None = None,
    ) -> None:
        if not selection:
            return
        v = _vector(values, size, "values", self.sensor)
        c = _matrix(covariance, size, "covariance", self.sensor)
        stamp = message.stamp_ns if stamp_ns is None else stamp_ns
        _append_part(out, self.sensor, selection, v, c, stamp, threshold)

    def _twist_part(
        self,
        out: Prepared,
        message: OdomMeasurement | TwistMeasurement,
        threshold: float,
    ) -> None:
        self._vector_part(
            out,
            message,
            self._twist,
            values=message.twist,
            covariance=message.twist_covariance,
            size=6,
            threshold=threshold,
            stamp_ns=self._twist_stamp_ns,
        )

    def _pose_part(
        self,
        out: Prepared,
        message: OdomMeasurement | PoseMeasurement,
        threshold: float,
    ) -> None:
        if not self._pose:
            return
        p = _vector(message.pose, 6, "pose", self.sensor)
        c = _matrix(message.pose_covariance, 6, "pose covariance", self.sensor)
        if not (self.spec.differential or self.spec.relative):
            self._vector_part(out, message, self._pose, p, c, 6, threshold)
            return
        if not (np.isfinite(p).all() and np.isfinite(c).all()):
            out.invalid += 1
            return
        current = _Pose(
            rotation=rpy_to_matrix(float(p[3]), float(p[4]), float(p[5])),
            position=p[0:3],
            covariance=c,
            stamp_ns=message.stamp_ns,
        )
        self._relative_or_differential(out, current, threshold)

    def _imu_parts(
        self,
        out: Prepared,
        message: ImuMeasurement,
        spec: ImuInput,
        orientation_rpy: Callable[[], np.ndarray],
    ) -> None:
        rotation = self._imu_orientation(out, message, spec)
        rates = _vector(message.angular_velocity, 3, "angular velocity", self.sensor)
        rates_covariance = _matrix(
            message.angular_velocity_covariance,
            3,
            "angular velocity covariance",
            self.sensor,
        )
        self._vector_part(
            out,
            message,
            self._twist,
            values=np.concatenate([np.zeros(3), rates]),
            covariance=_padded(rates_covariance),
            size=6,
            threshold=spec.angular_velocity_rejection_threshold,
        )
        if not self._accel:
            return
        acc = _vector(
            message.linear_acceleration, 3, "linear acceleration", self.sensor
        )
        if spec.remove_gravitational_acceleration:
            if rotation is None:
                rotation = rpy_to_matrix(*(float(a) for a in orientation_rpy()))
            acc = acc - rotation.T @ np.array([0.0, 0.0, self._gravity])
        self._vector_part(
            out,
            message,
            self._accel,
            values=acc,
            covariance=message.linear_acceleration_covariance,
            size=3,
            threshold=spec.linear_acceleration_rejection_threshold,
        )

    def _imu_orientation(
        self, out: Prepared, message: ImuMeasurement, spec: ImuInput
    ) -> np.ndarray | None:
        """Add the orientation part; return the IMU's rotation if it has one."""
        q = message.orientation
        covariance = _matrix(
            message.orientation_covariance, 3, "orientation covariance", self.sensor
        )
        if q is None or covariance[0, 0] == -1.0:
            return None
        q = _vector(q, 4, "orientation", self.sensor)
        norm = float(np.linalg.norm(q))
        if not (math.isfinite(norm) and norm > 0.0):
            out.invalid += bool(self._pose)
            return None
        rotation = quat_to_matrix(q / norm)
        if not self._pose:
            return rotation
        if not np.isfinite(covariance).all():
            out.invalid += 1
            return rotation
        cov6 = _padded(covariance)
        if spec.differential or spec.relative:
            current = _Pose(
                rotation=rotation,
                position=np.zeros(3),
                covariance=cov6,
                stamp_ns=message.stamp_ns,
            )
            self._relative_or_differential(out, current, spec.pose_rejection_threshold)
        else:
            self._vector_part(
                out,
                message,
                self._pose,
                values=np.concatenate([np.zeros(3), matrix_to_rpy(rotation)]),
                covariance=cov6,
                size=6,
                threshold=spec.pose_rejection_threshold,
            )
        return rotation

    def _relative_or_differential(
        self, out: Prepared, current: _Pose, threshold: float
    ) -> None:
        selection = self._pose
        stamp = current.stamp_ns
        if self.spec.differential:
            previous, self._previous = self._previous, current
            if previous is None:
                return
            stamp = self._rates_stamp(previous.stamp_ns, current.stamp_ns)
            dt_s = (current.stamp_ns - previous.stamp_ns) * 1e-9
            rot_t = previous.rotation.T
            delta_position = rot_t @ (current.position - previous.position)
            delta_rpy = matrix_to_rpy(rot_t @ current.rotation)
            if self._planar:
                delta_position[0:2] = _planar_log(delta_position, delta_rpy[2])
            values = np.concatenate([delta_position, delta_rpy]) / dt_s
            covariance = (current.covariance + previous.covariance) * dt_s
        else:
            if self._first is None:
                self._first = current
            first = self._first
            rot_t = first.rotation.T
            values = np.concatenate(
                [
                    rot_t @ (current.position - first.position),
                    matrix_to_rpy(rot_t @ current.rotation),
                ]
            )
            covariance = current.covariance
        _append_part(out, self.sensor, selection, values, covariance, stamp, threshold)


def _planar_log(delta_position: np.ndarray, delta_yaw: float) -> np.ndarray:
    """Body translation u with exp(u, Δψ) = the planar delta: V(Δψ)⁻¹·Δp."""
    dp = complex(float(delta_position[0]), float(delta_position[1]))
    if abs(delta_yaw) < 1e-6:
        u = dp * complex(1.0, -0.5 * delta_yaw)
    else:
        u = dp * (1j * delta_yaw) / (cmath.exp(1j * delta_yaw) - 1.0)
    return np.array([u.real, u.imag])


def _padded(covariance3: np.ndarray) -> np.ndarray:
    """A (3, 3) angular covariance placed in the rotational block of (6, 6)."""
    c = np.zeros((6, 6))
    c[3:6, 3:6] = covariance3
    return c


def _append_part(
    out, sensor, selection, values, covariance, stamp_ns: int, threshold: float
) -> None:
    """The selected components of ``values`` as one measurement part of
    ``out``; a part with a non-finite value or variance is counted invalid."""
    local = selection.local
    z = values[local]
    r = covariance[local][:, local]
    if not math.isfinite(float(z.sum()) + float(r.sum())):
        out.invalid += 1
        return
    out.parts.append(
        Part(
            sensor=sensor,
            stamp_ns=stamp_ns,
            positions=selection.positions,
            measured=z,
            covariance=_sanitised(r),
            angles=selection.angles,
            threshold_sigma=threshold,
        )
    )
