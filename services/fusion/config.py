"""FusionConfig: robot_localization's ``ekf_localization_node`` parameters, typed.

The names are robot_localization's (``frequency``, ``sensor_timeout``,
``two_d_mode``, ``odom0_config`` ...), so the seed's Appendix D ports line by
line: each ``odomN`` / ``imuN`` / ``twistN`` / ``poseN`` section becomes the
N-th entry of the ``odom`` / ``imu`` / ``twist`` / ``pose`` list, and its
``odomN_<param>`` keys become that entry's fields. ``odom0: /odom`` becomes
``key = "odom/wheel"`` (the Zenoh key, without the robot prefix). Times are
seconds, as in robot_localization. Defaults are Appendix D; where Appendix D
is silent, robot_localization's own defaults (``filter_base.cpp``,
``ros_filter.cpp``). ``history_length_s`` (robot_localization's
``history_length`` with ``smooth_lagged_data``) defaults to 1 s so late
phone-IMU samples are replayed rather than dropped. The wheel odometry's
``interval_twist`` (not in robot_localization) defaults on: base_driver's
twist is the counts since the previous packet over their time, a mean over
that interval, and applied at the interval's end it lags by half a packet
period (on the simulated lab loop: 12.4 → 10.5 cm back at the start).

A config vector lists 15 booleans in the order
``x, y, z, roll, pitch, yaw, vx, vy, vz, vroll, vpitch, vyaw, ax, ay, az``.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import msgspec
from msgspec import Meta

from mecanav.settings import NonNegative, Positive, PositiveInt, Section, require_below

STATE_SIZE = 15

ConfigVector = Annotated[list[bool], Meta(min_length=STATE_SIZE, max_length=STATE_SIZE)]

# robot_localization's default process noise (filter_base.cpp, FilterBase::reset).
_DEFAULT_PROCESS_NOISE = [
    0.05, 0.05, 0.06, 0.03, 0.03, 0.06,
    0.025, 0.025, 0.04, 0.01, 0.01, 0.02,
    0.01, 0.01, 0.015,
]  # fmt: skip

# Appendix D, odom0_config and imu0_config.
_ODOM0_CONFIG = [
    False, False, False,
    False, False, False,
    True, True, False,
    False, False, True,
    False, False, False,
]  # fmt: skip
_IMU0_CONFIG = [
    False, False, False,
    False, False, True,
    False, False, False,
    False, False, True,
    False, False, False,
]  # fmt: skip


def _check_covariance(name: str, values: list[float]) -> None:
    """Accept a 15-entry diagonal or a 225-entry row-major 15 × 15 matrix."""
    if len(values) not in (STATE_SIZE, STATE_SIZE * STATE_SIZE):
        raise ValueError(
            f"{name}: expected {STATE_SIZE} diagonal entries or "
            f"{STATE_SIZE * STATE_SIZE} row-major entries, got {len(values)}"
        )
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name}: every entry must be finite")
    if len(values) == STATE_SIZE:
        diagonal = values
    else:
        diagonal = [values[i * STATE_SIZE + i] for i in range(STATE_SIZE)]
        for i in range(STATE_SIZE):
            for j in range(i):
                a, b = values[i * STATE_SIZE + j], values[j * STATE_SIZE + i]
                if abs(a - b) > 1e-12 * max(1.0, abs(a), abs(b)):
                    raise ValueError(
                        f"{name}: expected a symmetric matrix, entry ({i}, {j}) "
                        f"is {a} but ({j}, {i}) is {b}"
                    )
    if any(v < 0.0 for v in diagonal):
        raise ValueError(f"{name}: diagonal entries must be >= 0, got {diagonal}")


class _Input(Section, frozen=True, kw_only=True):
    """Fields every robot_localization input shares (``<sensor>_<param>``)."""

    key: str
    config: ConfigVector
    differential: bool = False
    relative: bool = False
    queue_size: PositiveInt = 10
    # Ours: the twist is a mean since the previous message, applied at the
    # interval's middle (core.prepare); robot_localization applies it at the end.
    interval_twist: bool = False
    # Ours: this input's own timeout [s] for its diagnostics (robot_localization
    # has one for the filter); "filter": the filter's ``sensor_timeout``.
    sensor_timeout: Positive | Literal["filter"] = "filter"


class OdomInput(_Input, frozen=True, kw_only=True):
    """An ``odomN`` input: nav_msgs/Odometry, pose and twist parts gated apart."""

    pose_rejection_threshold: Positive = math.inf
    twist_rejection_threshold: Positive = math.inf


class ImuInput(_Input, frozen=True, kw_only=True):
    """An ``imuN`` input: orientation, angular velocity, linear acceleration."""

    pose_rejection_threshold: Positive = math.inf
    angular_velocity_rejection_threshold: Positive = math.inf
    linear_acceleration_rejection_threshold: Positive = math.inf
    remove_gravitational_acceleration: bool = False


class TwistInput(_Input, frozen=True, kw_only=True):
    """A ``twistN`` input: geometry_msgs/TwistWithCovarianceStamped."""

    twist_rejection_threshold: Positive = math.inf


class PoseInput(_Input, frozen=True, kw_only=True):
    """A ``poseN`` input: geometry_msgs/PoseWithCovarianceStamped."""

    pose_rejection_threshold: Positive = math.inf


# Scan odometry's default: the base's planar pose (x, y, yaw).
_SCAN_CONFIG = [
    True, True, False,
    False, False, True,
    False, False, False,
    False, False, False,
    False, False, False,
]  # fmt: skip


class ScanMatcherConfig(Section, frozen=True, kw_only=True):
    """Tunables of the sweep-to-keyframe matcher (:mod:`.core.scan_odometry`).

    Keyframe lines are fitted through the ``normal_neighbours`` nearest
    keyframe points within ``normal_radius_m`` whose spread across the line
    is at most ``max_line_spread`` of the spread along it. Point-to-line ICP
    pairs each point with the line whose centroid is nearest, within
    ``max_correspondence_m``, weighs residuals with a Huber kernel of width
    ``huber_m``, and stops after ``max_iterations`` or when a step is below
    ``converged_m`` / ``converged_rad``. No match: fewer than ``min_points``
    points, an inlier share below ``min_inlier_fraction``, or an RMS residual
    above ``max_rms_m``. A direction of the match's information matrix below
    ``degenerate_eigenvalue`` per point is degenerate (a corridor's axis): it
    keeps the prior and gets ``degenerate_variance_m2``. The keyframe is
    replaced after ``keyframe_distance_m`` / ``keyframe_angle_rad`` of motion
    from it or when the inlier share falls below ``keyframe_min_overlap``.
    A match's covariance is the Hessian's, the residual variance floored at
    ``range_sigma_m``², times ``covariance_scale``. Sweep times follow a
    steady timeline that moves ``stamp_gain`` of the way to each stamp.
    """

    min_points: Annotated[int, Meta(ge=10)] = 60
    normal_neighbours: Annotated[int, Meta(ge=3)] = 12
    normal_radius_m: Positive = 0.3
    max_line_spread: Positive = 0.15
    max_correspondence_m: Positive = 0.15
    huber_m: Positive = 0.02
    max_iterations: Annotated[int, Meta(ge=1)] = 50
    converged_m: Positive = 2e-4
    converged_rad: Positive = 2e-4
    min_inlier_fraction: Annotated[float, Meta(gt=0.0, le=1.0)] = 0.3
    max_rms_m: Positive = 0.05
    degenerate_eigenvalue: Positive = 0.02
    degenerate_variance_m2: Positive = 1.0
    keyframe_distance_m: Positive = 0.8
    keyframe_angle_rad: Positive = math.radians(35.0)
    keyframe_min_overlap: Annotated[float, Meta(gt=0.0, le=1.0)] = 0.6
    range_sigma_m: Positive = 0.01
    covariance_scale: Positive = 1.0
    stamp_gain: Annotated[float, Meta(gt=0.0, le=1.0)] = 0.02


class ScanOdometryConfig(Section, frozen=True, kw_only=True):
    """``[fusion.scan_odometry]``: the lidar's scans matched into pose measurements.

    Off by default (Appendix D has no such input). On, each scan on ``key``
    is de-skewed with the filter's twist (``deskew``), its returns between
    ``min_range_m`` and ``max_range_m`` are matched against a keyframe on a
    worker thread (:mod:`services.fusion.scan_input`), and the base's pose
    is handed to the filter in-process as the input ``laser`` (beside the
    configured ``poseN``; ``odom/laser`` carries a copy for others to see)
    with ``config`` (x, y, yaw by default), ``pose_rejection_threshold`` and
    its own ``sensor_timeout`` [s] (a revolution takes ~140 ms, longer than
    the filter's 0.1 s). Scans arriving while ``queue_size`` wait are dropped
    and counted.
    """

    enabled: bool = False
    key: str = "scan"
    config: ConfigVector = msgspec.field(default_factory=lambda: list(_SCAN_CONFIG))
    pose_rejection_threshold: Positive = math.inf
    sensor_timeout: Positive = 0.5
    queue_size: PositiveInt = 2
    deskew: bool = True
    min_range_m: NonNegative = 0.15
    max_range_m: Positive = 8.0
    matcher: ScanMatcherConfig = msgspec.field(default_factory=ScanMatcherConfig)

    def __post_init__(self) -> None:
        require_below(self, "min_range_m", "max_range_m")

    def as_pose_input(self) -> PoseInput:
        """The filter's settings for the scan odometry's poses."""
        return PoseInput(
            key="odom/laser",
            config=list(self.config),
            pose_rejection_threshold=self.pose_rejection_threshold,
            sensor_timeout=self.sensor_timeout,
            queue_size=max(2, self.queue_size),
        )


class FusionConfig(Section, frozen=True, kw_only=True):
    """The ``[fusion]`` section: the seed's Appendix D as defaults.

    ``frequency`` [Hz] is the output rate; ``sensor_timeout`` [s] is how long
    the filter waits for any measurement before it predicts without one;
    ``history_length_s`` [s] bounds the saved states used to replay late
    measurements (0 turns replay off: late measurements are then counted as
    too old). ``process_noise_covariance`` [units²/s, multiplied by Δt as in
    robot_localization] and ``initial_estimate_covariance`` take 15 diagonal
    entries or a full row-major 15 × 15 matrix.
    """

    frequency: Positive = 50.0
    sensor_timeout: Positive = 0.1
    transform_time_offset: float = 0.0
    two_d_mode: bool = True
    print_diagnostics: bool = True
    publish_tf: bool = True
    predict_to_current_time: bool = False
    map_frame: str = "map"
    odom_frame: str = "odom"
    base_link_frame: str = "base_link"
    world_frame: str = "odom"
    history_length_s: NonNegative = 1.0
    gravitational_acceleration: Positive = 9.80665
    process_noise_covariance: list[float] = msgspec.field(
        default_factory=lambda: list(_DEFAULT_PROCESS_NOISE)
    )
    initial_estimate_covariance: list[float] = msgspec.field(
        default_factory=lambda: [1e-9] * STATE_SIZE
    )
    odom: list[OdomInput] = msgspec.field(
        default_factory=lambda: [
            OdomInput(
                key="odom/wheel",
                config=list(_ODOM0_CONFIG),
                differential=True,
                queue_size=10,
                interval_twist=True,
            )
        ]
    )
    imu: list[ImuInput] = msgspec.field(
        default_factory=lambda: [
            ImuInput(
                key="imu/phone",
                config=list(_IMU0_CONFIG),
                differential=False,
                queue_size=10,
                remove_gravitational_acceleration=True,
            )
        ]
    )
    twist: list[TwistInput] = msgspec.field(default_factory=list)
    pose: list[PoseInput] = msgspec.field(default_factory=list)
    scan_odometry: ScanOdometryConfig = msgspec.field(
        default_factory=ScanOdometryConfig
    )

    def __post_init__(self) -> None:
        _check_covariance("process_noise_covariance", self.process_noise_covariance)
        _check_covariance(
            "initial_estimate_covariance", self.initial_estimate_covariance
        )
        if self.world_frame not in (self.odom_frame, self.map_frame):
            raise ValueError(
                f"world_frame: expected odom_frame {self.odom_frame!r} or "
                f"map_frame {self.map_frame!r}, got {self.world_frame!r}"
            )
        keys = [inp.key for inp in (*self.odom, *self.imu, *self.twist, *self.pose)]
        repeated = sorted({k for k in keys if keys.count(k) > 1})
        if repeated:
            raise ValueError(
                f"inputs: expected each key to feed one input, repeated {repeated}"
            )
