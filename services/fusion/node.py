"""fusion: fuse wheel odometry and IMUs into ``odom`` and tf odom→base_link.

Each input sample is applied as it arrives, at its own stamp (one older
than the filter's time by rewinding and replaying, see the core), and at
each tick (``frequency``) the filter predicts to now if its inputs have
gone quiet and the estimate is published as ``Odometry`` (with covariance)
and as the transform ``world_frame`` → ``base_link_frame``. Diagnostics per input go to
``status/fusion`` once a second when ``print_diagnostics`` is on.
Samples are not held for the tick in ``queue_size`` queues as
robot_localization's callbacks do: a node that falls behind (a busy Pi)
would drop whole bursts of them there, and a filter fusing velocities loses
the distance they covered; here a burst costs replays instead.

Inputs are the config's ``odom`` (``Odometry``), ``imu`` (``Imu``),
``twist`` (``TwistWithCovarianceStamped``) and ``pose``
(``PoseWithCovarianceStamped``) sections, each on its key. An IMU
whose ``frame_id`` is a mount of the robot description (``imu``, ``phone``)
is rotated into ``base_link`` as robot_localization does with the
base_link → sensor transform (lever arms ignored, as there); other data is
taken as already in ``base_link`` (twists) and the world frame (poses).

With ``[fusion.scan_odometry] enabled``, scans on its ``key`` are matched
against a keyframe on a worker thread (:mod:`.scan_input`); each match's
pose in the world frame is handed to the filter in-process as the input
``laser`` (the operator's config runs as written; no pose input is added to
it), fused at its own stamp, and a copy goes out on ``odom/laser``. Its
counters (received, dropped, matched, degenerate, chain starts and no-match
reasons) join the diagnostics as ``scan.*``; its rate, last stamp and
rejections are those of the input ``laser``. A set pose starts a new chain
there.

``fusion/set_pose`` (``SetPoseRequest``) restarts the filter at the given
pose, robot_localization's ``set_pose`` service: the pose must be in the
world frame (or name no frame); a zero stamp means now. Refusals answer
``ok = False`` with the code :func:`error_code` gives.
"""

from __future__ import annotations

import logging

import numpy as np

from mecanav.config import MecanavConfig
from mecanav.geometry import (
    Transform,
    matrix_to_rpy,
    quat_from_rpy,
    quat_to_matrix,
    quat_to_rpy,
    rpy_to_matrix,
)
from mecanav.robot import RobotDescription
from mecanav.runtime import Call, Node, Sample, Tick
from schemas import (
    Diagnostics,
    Imu,
    LaserScan,
    Message,
    Odometry,
    Pose,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
    Quaternion,
    Service,
    SetPoseRequest,
    SetPoseResponse,
    Topic,
    Twist,
    TwistWithCovariance,
    TwistWithCovarianceStamped,
    Vector3,
)
from schemas.status import Level

from .config import FusionConfig
from .core import (
    BadPoseError,
    ConfigError,
    Ekf,
    FilterState,
    FusionError,
    ImuMeasurement,
    Measurement,
    OdomMeasurement,
    PoseMeasurement,
    SensorStatus,
    SetPose,
    TwistMeasurement,
)
from .scan_input import ScanInput

log = logging.getLogger(__name__)


class BadFrameError(FusionError):
    """A set_pose request in a frame other than the filter's world frame."""


def error_code(err: FusionError) -> str:
    """The one place fusion's errors become reply codes."""
    match err:
        case BadPoseError():
            return "BadPose"
        case BadFrameError():
            return "BadFrame"
    return "Failed"


def to_set_pose(request: SetPoseRequest, world_frame: str, now_ns: int) -> SetPose:
    """The core's set_pose of a request; raises :class:`BadFrameError`.

    An empty ``frame_id`` is taken as the world frame, a zero stamp as now.
    """
    pose = request.pose
    if pose.frame_id not in ("", world_frame):
        raise BadFrameError(
            f"set_pose: expected a pose in {world_frame!r}, got one in "
            f"{pose.frame_id!r}"
        )
    return SetPose(
        stamp_ns=pose.stamp_ns or now_ns,
        pose=_pose6(pose.pose.pose),
        covariance=pose.pose.covariance_matrix,
    )


def set_pose(
    ekf: Ekf, request: SetPoseRequest, cfg: FusionConfig, now_ns: int
) -> SetPoseResponse:
    """Answer one ``fusion/set_pose`` call."""
    try:
        ekf.set_pose(to_set_pose(request, cfg.world_frame, now_ns))
    except FusionError as err:
        log.warning("set_pose refused: %s", err)
        return SetPoseResponse(ok=False, error_code=error_code(err), error=str(err))
    log.info("pose set to %s", request.pose.pose.pose.to_2d())
    return SetPoseResponse()


def run(config: MecanavConfig, node: Node) -> None:
    cfg: FusionConfig = config.fusion
    inputs = _input_topics(cfg, node)
    sensor_of = {topic.expr: name for name, topic in inputs.items()}
    sources: list[Topic | Service] = [*inputs.values(), node.keys.fusion_set_pose]
    scans: ScanInput | None = None
    scan_key = ""
    if cfg.scan_odometry.enabled:
        # The worker posts its pose measurements into this loop.
        scan_key = f"{node.keys.robot}/{cfg.scan_odometry.key}"
        sources.append(Topic(scan_key, LaserScan))
        scans = ScanInput(cfg.scan_odometry, config.robot.laser, cfg.world_frame, node)
    ekf = Ekf(cfg)
    mounts = mount_rotations(config.robot)
    diagnostics_period_ns = 1_000_000_000  # robot_localization's 1 Hz updater
    next_diagnostics_ns = 0
    log.info("fusing %s at %.0f Hz", ", ".join(sensor_of), cfg.frequency)
    for event in node.inputs(*sources, tick_s=1.0 / cfg.frequency):
        match event:
            case Sample(key=key, message=LaserScan() as scan) if key == scan_key:
                assert scans is not None
                scans.offer(scan, ekf.state())
            case PoseMeasurement() as measured:  # posted by the scan worker
                ekf.process(measured)
            case Sample(key=key, message=message):
                try:
                    measurement = to_measurement(sensor_of[key], message, mounts)
                except ValueError as err:
                    log.warning("dropped a message on %s: %s", key, err)
                    continue
                ekf.process(measurement)
            case Call(request=SetPoseRequest() as request) as call:
                reply = set_pose(ekf, request, cfg, node.clock.now_ns())
                if reply.ok and scans is not None:
                    scans.restart()
                call.reply(reply)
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
                    extra = scans.diagnostics() if scans is not None else {}
                    node.publish(
                        node.keys.status("fusion"),
                        to_diagnostics(now, ekf.sensor_status(now), ekf, extra),
                    )


def _input_topics(cfg: FusionConfig, node: Node) -> dict[str, Topic]:
    """Input name (``odom0`` …) → the topic it is read from."""
    if cfg.world_frame != cfg.odom_frame:
        raise ConfigError(
            f"fusion.world_frame: expected the odom frame {cfg.odom_frame!r}; "
            f"publishing {cfg.world_frame!r} → {cfg.odom_frame!r} as "
            "robot_localization does in map mode is not wired yet"
        )
    robot = node.keys.robot
    topics: dict[str, Topic] = {}
    for kind, sections, message_type in (
        ("odom", cfg.odom, Odometry),
        ("imu", cfg.imu, Imu),
        ("twist", cfg.twist, TwistWithCovarianceStamped),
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
    return quat_to_rpy(np.array([q.x, q.y, q.z, q.w]))


def _pose6(pose: Pose) -> np.ndarray:
    p = pose.position
    return np.concatenate([[p.x, p.y, p.z], _rpy(pose.orientation)])


def _twist6(twist: Twist) -> np.ndarray:
    v, w = twist.linear, twist.angular
    return np.array([v.x, v.y, v.z, w.x, w.y, w.z])


def to_measurement(
    sensor: str,
    message: Message,
    mounts: dict[str, np.ndarray],
) -> Measurement:
    """The core's measurement of a wire message for input ``sensor``: an
    ``Odometry``, ``Imu``, ``TwistWithCovarianceStamped`` or
    ``PoseWithCovarianceStamped`` (another type is a ``TypeError``).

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
        case TwistWithCovarianceStamped():
            return TwistMeasurement(
                sensor=sensor,
                stamp_ns=message.stamp_ns,
                twist=_twist6(message.twist.twist),
                twist_covariance=message.twist.covariance_matrix,
            )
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
            world_base = quat_to_matrix(orientation) @ mount.T
            orientation = quat_from_rpy(*matrix_to_rpy(world_base))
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


def to_diagnostics(
    now_ns: int,
    sensors: list[SensorStatus],
    ekf: Ekf,
    extra: dict[str, float] | None = None,
) -> Diagnostics:
    """robot_localization's diagnostics: one level, and figures per input,
    then the ``extra`` ones (the scan matcher's ``scan.*`` counters)."""
    quiet = [s.sensor for s in sensors if s.timed_out]
    level: Level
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
    values.update(extra or {})
    return Diagnostics(
        stamp_ns=now_ns, service="fusion", level=level, message=message, values=values
    )
