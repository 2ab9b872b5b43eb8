"""The fusion node over real Zenoh on loopback, on a test clock."""

from __future__ import annotations

import contextlib
import math
import queue
import threading

import numpy as np
import pytest

from mecanav.config import MecanavConfig
from mecanav.robot import PhoneMount, RobotDescription
from mecanav.runtime import Node, ServiceError, SettableClock
from schemas import (
    Imu,
    Odometry,
    Pose,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
    Quaternion,
    SetPoseRequest,
    Topic,
    Twist,
    TwistWithCovariance,
    TwistWithCovarianceStamped,
    Vector3,
)
from services.fusion import node as fusion_node
from services.fusion.config import FusionConfig, TwistInput
from services.fusion.core import BadPoseError, ConfigError
from tests.conftest import loopback

PERIOD_NS = 20_000_000  # the default frequency, 50 Hz

# The node runs in a thread beside the test, whose messages must reach it
# before the clock it sets makes the node tick: on a loaded 2-core machine
# (load 5+) a tick now and then goes out first.
pytestmark = pytest.mark.flaky(reruns=2)


def _odom(stamp_ns: int, vx: float) -> Odometry:
    return Odometry(
        stamp_ns=stamp_ns,
        frame_id="odom",
        twist=TwistWithCovariance(
            twist=Twist(linear=Vector3(x=vx)),
            covariance=tuple((1e-4 if i % 7 == 0 else 0.0) for i in range(36)),
        ),
    )


def _imu(stamp_ns: int, yaw: float) -> Imu:
    return Imu(
        stamp_ns=stamp_ns,
        frame_id="base_link",  # as imu_bridge publishes it
        orientation=Quaternion.from_yaw(yaw),
        orientation_covariance=(1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 1e-4),
        angular_velocity_covariance=(1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 1e-4),
        linear_acceleration=Vector3(z=9.80665),
        linear_acceleration_covariance=(1e-2, 0, 0, 0, 1e-2, 0, 0, 0, 1e-2),
    )


@contextlib.contextmanager
def _serving(port: int, config: MecanavConfig):
    """The fusion node on a test clock, and a client node talking to it."""
    clock = SettableClock(start_ns=1_000_000_000)
    with (
        Node("fusion", loopback(listen_port=port), clock=clock) as server,
        Node("driver", loopback(connect_port=port)) as client,
    ):
        thread = threading.Thread(target=fusion_node.run, args=(config, server))
        thread.start()
        client.wait(0.5)
        try:
            yield clock, client
        finally:
            server.stop()
            thread.join(5)


@pytest.fixture
def running(port):
    with _serving(port, MecanavConfig()) as pair:
        yield pair


def _first(outputs: queue.Queue, step, ticks: int = 100):
    """Step the clock until the node publishes; that first output."""
    for _ in range(ticks):
        step()
        try:
            return outputs.get(timeout=0.2)
        except queue.Empty:
            continue
    pytest.fail(f"no output within {ticks} ticks")


def test_node_publishes_odom_and_tf_at_frequency_from_wheels_and_phone(running):
    clock, client = running
    odom, tf, status = queue.Queue(), queue.Queue(), queue.Queue()
    client.subscribe(client.keys.odom, odom.put)
    client.subscribe(client.keys.tf("odom", "base_link"), tf.put)
    client.subscribe(client.keys.status("fusion"), status.put)
    client.wait(0.3)
    wheel, phone = (
        client.publisher(client.keys.odom_wheel),
        client.publisher(client.keys.imu_phone),
    )

    def step() -> int:
        now = clock.now_ns() + PERIOD_NS
        wheel.put(_odom(now, vx=0.5))
        phone.put(_imu(now - 5_000_000, yaw=0.0))
        clock.set(now)
        return now

    # Until the first measurement reaches the filter nothing is published.
    first = _first(odom, step)
    ticks = 100
    outputs = []
    for _ in range(ticks):
        step()
        outputs.append(odom.get(timeout=5))
    # One Odometry per tick: 100 in 2 s of the node's clock is 50 Hz.
    assert len(outputs) == ticks
    span_s = (outputs[-1].stamp_ns - first.stamp_ns) / 1e9
    assert span_s == pytest.approx(ticks * PERIOD_NS / 1e9, abs=0.05)
    last = outputs[-1]
    assert (last.frame_id, last.child_frame_id) == ("odom", "base_link")
    assert last.twist.twist.linear.x == pytest.approx(0.5, abs=1e-3)
    travelled = last.pose.pose.position.x - first.pose.pose.position.x
    assert travelled == pytest.approx(0.5 * span_s, abs=0.02)
    assert math.isfinite(last.pose.covariance[0]) and len(last.pose.covariance) == 36
    transform = tf.get(timeout=5)
    assert (transform.frame_id, transform.child_frame_id) == ("odom", "base_link")
    reports = [status.get(timeout=5)]
    while not status.empty():
        reports.append(status.get_nowait())
    # Once a second of the node's clock: two or three over the drive.
    assert len(reports) >= 2
    diagnostics = reports[-1]
    assert diagnostics.service == "fusion" and diagnostics.level == "ok"
    assert diagnostics.values["odom0.received"] > 0
    assert "imu0.rate_hz" in diagnostics.values


def test_node_reports_quiet_inputs_and_keeps_predicting_when_all_stop(running):
    clock, client = running
    odom, status = queue.Queue(), queue.Queue()
    client.subscribe(client.keys.odom, odom.put)
    client.subscribe(client.keys.status("fusion"), status.put)
    client.wait(0.3)
    wheel = client.publisher(client.keys.odom_wheel)
    phone = client.publisher(client.keys.imu_phone)

    def tick(with_wheel: bool, with_phone: bool) -> Odometry | None:
        now = clock.now_ns() + PERIOD_NS
        if with_wheel:
            wheel.put(_odom(now, vx=0.2))
        if with_phone:
            phone.put(_imu(now, yaw=0.0))
        clock.set(now)
        try:
            return odom.get(timeout=0.5)
        except queue.Empty:
            return None

    def last_report():
        reports = [status.get(timeout=5)]
        while not status.empty():
            reports.append(status.get_nowait())
        return reports[-1]

    while tick(True, True) is None:
        pass
    for _ in range(60):  # 1.2 s with the phone silent
        assert tick(True, False) is not None
    report = last_report()
    assert report.level == "warn" and "imu0" in report.message
    assert report.values["imu0.timed_out"] == 1.0
    assert report.values["odom0.timed_out"] == 0.0
    quiet = [tick(False, False) for _ in range(60)]  # 1.2 s with nothing
    assert all(m is not None for m in quiet)
    # Predicting only: stamps follow the clock, the pose keeps moving at the
    # last velocity and its variance grows.
    assert quiet[-1].stamp_ns == clock.now_ns()
    assert quiet[-1].pose.covariance[0] > quiet[0].pose.covariance[0]
    assert quiet[-1].pose.pose.position.x > quiet[0].pose.pose.position.x
    assert last_report().level == "error"


def test_wire_messages_convert_to_core_measurements():
    imu = fusion_node.to_measurement("imu0", _imu(5, yaw=0.7), {})
    assert imu.orientation is not None
    assert imu.orientation[2] == pytest.approx(math.sin(0.35))
    blind = Imu(stamp_ns=6, orientation_covariance=(-1.0,) + (0.0,) * 8)
    assert fusion_node.to_measurement("imu0", blind, {}).orientation is None
    odom = fusion_node.to_measurement("odom0", _odom(7, vx=0.3), {})
    assert odom.twist[0] == 0.3 and odom.twist_covariance[0, 0] == 1e-4
    assert odom.pose_covariance.shape == (6, 6)


def test_map_mode_which_the_node_cannot_serve_yet_fails_at_start(port):
    config = MecanavConfig(fusion=FusionConfig(world_frame="map"))
    with Node("fusion", loopback(listen_port=port)) as server:
        with pytest.raises(ConfigError, match="not wired yet"):
            fusion_node.run(config, server)


def _pose_request(
    x: float, y: float, yaw: float, frame_id: str = "odom", stamp_ns: int = 0
) -> SetPoseRequest:
    return SetPoseRequest(
        pose=PoseWithCovarianceStamped(
            stamp_ns=stamp_ns,
            frame_id=frame_id,
            pose=PoseWithCovariance(
                pose=Pose(
                    position=Vector3(x=x, y=y), orientation=Quaternion.from_yaw(yaw)
                ),
                covariance=tuple((1e-3 if i % 7 == 0 else 0.0) for i in range(36)),
            ),
        )
    )


def test_set_pose_restarts_the_estimate_there_and_refusals_carry_codes(running):
    """Wheels alone at 0.5 m/s forward; set_pose to (2, 3, 1 rad) at the
    current time: from then on the pose starts there and moves along the new
    heading, (cos 1, sin 1) · 0.5 m/s. A pose in another frame is refused
    with BadFrame, a NaN one with BadPose; neither changes the estimate."""
    clock, client = running
    odom = queue.Queue()
    client.subscribe(client.keys.odom, odom.put)
    client.wait(0.3)
    wheel = client.publisher(client.keys.odom_wheel)

    def step() -> None:
        now = clock.now_ns() + PERIOD_NS
        wheel.put(_odom(now, vx=0.5))
        clock.set(now)

    _first(odom, step)
    for _ in range(20):
        step()
    client.call(client.keys.fusion_set_pose, _pose_request(2.0, 3.0, 1.0))
    with pytest.raises(ServiceError) as frame:
        client.call(client.keys.fusion_set_pose, _pose_request(9.0, 9.0, 0.0, "map"))
    assert frame.value.code == "BadFrame"
    with pytest.raises(ServiceError) as nan:  # refused at the node's door
        client.call(client.keys.fusion_set_pose, _pose_request(math.nan, 0.0, 0.0))
    assert nan.value.code == "BadRequest" and "position.x" in str(nan.value)
    set_at_ns = clock.now_ns()
    while not odom.empty():
        odom.get_nowait()
    outputs = []
    for _ in range(50):
        step()
        outputs.append(odom.get(timeout=5))
    last = outputs[-1]
    elapsed_s = (last.stamp_ns - set_at_ns) / 1e9
    assert elapsed_s == pytest.approx(1.0, abs=0.05)
    p = last.pose.pose
    assert p.position.x == pytest.approx(
        2.0 + 0.5 * elapsed_s * math.cos(1.0), abs=0.03
    )
    assert p.position.y == pytest.approx(
        3.0 + 0.5 * elapsed_s * math.sin(1.0), abs=0.03
    )
    assert p.orientation.yaw == pytest.approx(1.0, abs=1e-3)


def test_a_set_pose_request_converts_to_the_cores_and_names_its_frame():
    request = _pose_request(1.0, -2.0, 0.5, frame_id="", stamp_ns=0)
    pose = fusion_node.to_set_pose(request, "odom", now_ns=42)
    assert pose.stamp_ns == 42
    np.testing.assert_allclose(pose.pose, [1.0, -2.0, 0.0, 0.0, 0.0, 0.5], atol=1e-12)
    assert pose.covariance[5, 5] == 1e-3
    with pytest.raises(fusion_node.BadFrameError, match="'map'"):
        fusion_node.to_set_pose(_pose_request(0, 0, 0, "map"), "odom", now_ns=1)
    assert fusion_node.error_code(BadPoseError("x")) == "BadPose"
    assert fusion_node.error_code(fusion_node.BadFrameError("x")) == "BadFrame"
    assert fusion_node.error_code(ConfigError("x")) == "Failed"


def test_a_twist_input_alone_drives_the_estimate(port):
    """One ``twist0`` input (vx, vy, vyaw of a TwistWithCovarianceStamped)
    and nothing else: 0.2 m/s sideways and 0.5 rad/s, so after t seconds
    the heading is 0.5 t and the robot has moved along the arc
    x = −0.4 (1 − cos 0.5 t), y = 0.4 sin 0.5 t (radius v / ω = 0.4 m)."""
    vel = [False] * 6 + [True, True, False, False, False, True] + [False] * 3
    config = MecanavConfig(
        fusion=FusionConfig(
            odom=[], imu=[], twist=[TwistInput(key="vel/measured", config=vel)]
        )
    )
    with _serving(port, config) as (clock, client):
        odom = queue.Queue()
        client.subscribe(client.keys.odom, odom.put)
        client.wait(0.3)
        topic = Topic(f"{client.keys.robot}/vel/measured", TwistWithCovarianceStamped)
        twist = client.publisher(topic)

        def step() -> None:
            now = clock.now_ns() + PERIOD_NS
            twist.put(
                TwistWithCovarianceStamped(
                    stamp_ns=now,
                    frame_id="base_link",
                    twist=TwistWithCovariance(
                        twist=Twist(linear=Vector3(y=0.2), angular=Vector3(z=0.5)),
                        covariance=tuple(
                            (1e-6 if i % 7 == 0 else 0.0) for i in range(36)
                        ),
                    ),
                )
            )
            clock.set(now)

        first = _first(odom, step)
        for _ in range(100):
            step()
            last = odom.get(timeout=5)
        t = (last.stamp_ns - first.stamp_ns) / 1e9
        assert t == pytest.approx(2.0, abs=0.05)
        p0, p = first.pose.pose, last.pose.pose
        assert p.orientation.yaw - p0.orientation.yaw == pytest.approx(
            0.5 * t, abs=0.01
        )
        assert p.position.x - p0.position.x == pytest.approx(
            -0.4 * (1 - math.cos(0.5 * t)), abs=0.01
        )
        assert p.position.y - p0.position.y == pytest.approx(
            0.4 * math.sin(0.5 * t), abs=0.01
        )
        assert last.twist.twist.linear.y == pytest.approx(0.2, abs=1e-3)


def test_a_phone_mounted_turned_is_rotated_into_base_link():
    """Phone turned +90° about z: its x axis is the base's y; a base heading
    of 0.2 rad reads 0.2 + π/2 on the phone."""
    robot = RobotDescription(phone=PhoneMount(preset="rpy", z=0.2, yaw=math.pi / 2))
    mounts = fusion_node.mount_rotations(robot)
    assert set(mounts) == {"phone"}
    reading = Imu(
        stamp_ns=1,
        frame_id="phone",
        orientation=Quaternion.from_yaw(0.2 + math.pi / 2),
        orientation_covariance=(1e-4, 0, 0, 0, 4e-4, 0, 0, 0, 9e-4),
        angular_velocity=Vector3(x=1.0, z=0.3),
        linear_acceleration=Vector3(x=2.0, z=9.8),
    )
    m = fusion_node.to_measurement("imu0", reading, mounts)
    np.testing.assert_allclose(m.angular_velocity, [0.0, 1.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(m.linear_acceleration, [0.0, 2.0, 9.8], atol=1e-12)
    assert 2 * math.atan2(m.orientation[2], m.orientation[3]) == pytest.approx(0.2)
    np.testing.assert_allclose(
        np.diag(m.orientation_covariance), [4e-4, 1e-4, 9e-4], atol=1e-15
    )
