"""fusion: fuse wheel odometry and IMUs into ``odom`` and tf odom→base_link.

robot_localization's cycle: every input sample is queued, and at each tick
(``frequency``) the queues are integrated in stamp order, the filter
predicts to now if its inputs have gone quiet, and the estimate is
published as ``Odometry`` (with covariance) and as the transform
``world_frame`` → ``base_link_frame``. Diagnostics per input go to
``status/fusion`` once a second when ``print_diagnostics`` is on.

Inputs are the config's ``odom`` (``Odometry``), ``imu`` (``Imu``) and
``pose`` (``PoseWithCovarianceStamped``) sections, each on its key. An IMU
whose ``frame_id`` is a mount of the robot description (``imu``, ``phone``)
is rotated into ``base_link`` as robot_localization does with the
base_link → sensor transform (lever arms ignored, as there); other data is
taken as already in ``base_link`` (twists) and the world frame (poses).
"""

from __future__ import annotations

import logging

import numpy as np

from mecanav.config import MecanavConfig
from mecanav.geometry import Transform
from mecanav.robot import RobotDescription
from mecanav.runtime import Node, Sample, Tick
from schemas import (
    Diagnostics,
    Imu,
    Odometry,
    Pose,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
    Quaternion,
    Topic,
    Twist,
    TwistWithCovariance,
    Vector3,
)

from .config import FusionConfig
from .core import (
    ConfigError,
    Ekf,
    FilterState,
    ImuMeasurement,
    Measurement,
    OdomMeasurement,
    PoseMeasurement,
    SensorStatus,
)
from .core.rotation import (
    matrix_to_rpy,
    quaternion_to_matrix,
    quaternion_to_rpy,
    rpy_to_matrix,
    rpy_to_quaternion,
)

log = logging.getLogger(__name__)


def run(config: MecanavConfig, node: Node) -> None:
    cfg: FusionConfig = config.fusion
    ekf = Ekf(cfg)
    mounts = mount_rotations(config.robot)
    inputs = _input_topics(cfg, node)
    sensor_of = {topic.expr: name for name, topic in inputs.items()}
    diagnostics_period_ns = 1_000_000_000  # robot_localization's 1 Hz updater
    next_diagnostics_ns = 0
    log.info("fusing %s at %.0f Hz", ", ".join(sensor_of), cfg.frequency)
    for event in node.inputs(*inputs.values(), tick_s=1.0 / cfg.frequency):
        match event:
            case Sample(key=key, message=message):
                try:
                    measurement = to_measurement(sensor_of[key], message, mounts)
                except ValueError as err:
                    log.warning("dropped a message on %s: %s", key, err)
                    continue
                ekf.enqueue(measurement)
            case Tick(now_ns=now):
                state = ekf.update(now)
                if state.initialized:
                    node.publish(node.keys.odom, to_odometry(state, cfg))
                    if cfg.publish_tf:
                        node.publish_transform(
                            cfg.world_frame,
                            cfg.base_link_frame,
                            Transform(state.position, state.orientation),
                            state.stamp_ns + round(cfg.transform_time_offset * 1e9),
                        )
                if cfg.print_diagnostics and now >= next_diagnostics_ns:
                    next_diagnostics_ns = now + diagnostics_period_ns
                    node.publish(
                        node.keys.status("fusion"),
                        to_diagnostics(now, ekf.sensor_status(now), ekf),
                    )


def _input_topics(cfg: FusionConfig, node: Node) -> dict[str, Topic]:
    """Input name (``odom0`` …) → the topic it is read from."""
    if cfg.world_frame != cfg.odom_frame:
        raise ConfigError(
            f"fusion.world_frame: expected the odom frame {cfg.odom_frame!r}; "
            f"publishing {cfg.world_frame!r} → {cfg.odom_frame!r} as "
            "robot_localization does in map mode is not wired yet"
        )
    if cfg.twist:
        raise ConfigError(
            "fusion.twist: twist inputs need a TwistWithCovarianceStamped "
            f"schema, which schemas/ does not have yet; got {len(cfg.twist)}"
        )
    robot = node.keys.robot
    topics: dict[str, Topic] = {}
    for kind, sections, message_type in (
        ("odom", cfg.odom, Odometry),
        ("imu", cfg.imu, Imu),
        ("pose", cfg.pose, PoseWithCovarianceStamped),
    ):
        for index, section in enumerate(sections):
            topics[f"{kind}{index}"] = Topic(f"{robot}/{section.key}", message_type)
    return topics


def mount_rotations(robot: RobotDescription) -> dict[str, np.ndarray]:
    """Frame id → rotation (3 × 3) of each IMU mounted turned in ``base_link``."""
    return {
        frame: rpy_to_matrix(mount.roll, mount.pitch, mount.yaw)
        for frame, mount in (("imu", robot.imu), ("phone", robot.phone.resolved()))
        if (mount.roll, mount.pitch, mount.yaw) != (0.0, 0.0, 0.0)
    }


def _rpy(q: Quaternion) -> np.ndarray:
    return quaternion_to_rpy(np.array([q.x, q.y, q.z, q.w]))


def _pose6(pose: Pose) -> np.ndarray:
    p = pose.position
    return np.concatenate([[p.x, p.y, p.z], _rpy(pose.orientation)])


def _twist6(twist: Twist) -> np.ndarray:
    v, w = twist.linear, twist.angular
    return np.array([v.x, v.y, v.z, w.x, w.y, w.z])


def to_measurement(
    sensor: str,
    message: Odometry | Imu | PoseWithCovarianceStamped,
    mounts: dict[str, np.ndarray],
) -> Measurement:
    """The core's measurement of a wire message for input ``sensor``.

    ``mounts`` (from :func:`mount_rotations`) turns IMU data into base_link.

    Unknown (empty) covariances become zeros, which the core treats as
    robot_localization does: raised to its minimum variance.
    """
    match message:
        case Odometry():
            return OdomMeasurement(
                sensor=sensor,
                stamp_ns=message.stamp_ns,
                pose=_pose6(message.pose.pose),
                pose_covariance=message.pose.covariance_matrix,
                twist=_twist6(message.twist.twist),
                twist_covariance=message.twist.covariance_matrix,
            )
        case Imu():
            return _imu_measurement(sensor, message, mounts.get(message.frame_id))
        case PoseWithCovarianceStamped():
            return PoseMeasurement(
                sensor=sensor,
                stamp_ns=message.stamp_ns,
                pose=_pose6(message.pose.pose),
                pose_covariance=message.pose.covariance_matrix,
            )
    raise TypeError(f"{sensor}: no conversion for {type(message).__name__}")


def _imu_measurement(
    sensor: str, message: Imu, mount: np.ndarray | None
) -> ImuMeasurement:
    orientation_cov, angular_cov, linear_cov = message.covariances()
    q = message.orientation
    w, a = message.angular_velocity, message.linear_acceleration
    orientation = np.array([q.x, q.y, q.z, q.w]) if message.has_orientation else None
    angular = np.array([w.x, w.y, w.z])
    linear = np.array([a.x, a.y, a.z])
    if mount is not None:
        # Vectors v_base = R·v_sensor, covariances R·C·Rᵀ; the base's
        # orientation in the world is world←sensor composed with sensor←base.
        angular, linear = mount @ angular, mount @ linear
        angular_cov = mount @ angular_cov @ mount.T
        linear_cov = mount @ linear_cov @ mount.T
        if orientation is not None:
            world_base = quaternion_to_matrix(orientation) @ mount.T
            orientation = rpy_to_quaternion(*matrix_to_rpy(world_base))
            orientation_cov = mount @ orientation_cov @ mount.T
    return ImuMeasurement(
        sensor=sensor,
        stamp_ns=message.stamp_ns,
        orientation=orientation,
        orientation_covariance=orientation_cov,
        angular_velocity=angular,
        angular_velocity_covariance=angular_cov,
        linear_acceleration=linear,
        linear_acceleration_covariance=linear_cov,
    )


def to_odometry(state: FilterState, cfg: FusionConfig) -> Odometry:
    """The estimate as ``Odometry``: pose in the world frame, twist in base_link."""
    p, q = state.position, state.orientation
    v, w = state.linear_velocity, state.angular_velocity
    return Odometry(
        stamp_ns=state.stamp_ns,
        frame_id=cfg.world_frame,
        child_frame_id=cfg.base_link_frame,
        pose=PoseWithCovariance(
            pose=Pose(
                position=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                orientation=Quaternion(
                    x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])
                ),
            ),
            covariance=tuple(state.pose_covariance.ravel().tolist()),
        ),
        twist=TwistWithCovariance(
            twist=Twist(
                linear=Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2])),
                angular=Vector3(x=float(w[0]), y=float(w[1]), z=float(w[2])),
            ),
            covariance=tuple(state.twist_covariance.ravel().tolist()),
        ),
    )


def to_diagnostics(now_ns: int, sensors: list[SensorStatus], ekf: Ekf) -> Diagnostics:
    """robot_localization's diagnostics: one level, and figures per input."""
    quiet = [s.sensor for s in sensors if s.timed_out]
    if not ekf.initialized:
        level, message = "stale", "waiting for the first measurement"
    elif len(quiet) == len(sensors):
        level, message = "error", "every input timed out: predicting only"
    elif quiet:
        level, message = "warn", f"timed out: {', '.join(quiet)}"
    else:
        level, message = "ok", "all inputs fresh"
    values: dict[str, float] = {
        "rewinds": float(ekf.rewinds),
        "numerical_faults": float(ekf.numerical_faults),
    }
    for s in sensors:
        for field in (
            "rate_hz", "received", "applied", "outliers", "invalid",
            "out_of_order", "too_old", "dropped", "replayed",
        ):  # fmt: skip
            values[f"{s.sensor}.{field}"] = float(getattr(s, field))
        values[f"{s.sensor}.timed_out"] = float(s.timed_out)
    return Diagnostics(
        stamp_ns=now_ns, service="fusion", level=level, message=message, values=values
    )
