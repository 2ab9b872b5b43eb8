"""A node's loop over real Zenoh on loopback: samples, calls, ticks and stopping."""

from __future__ import annotations

import threading

import pytest

from mecanav.runtime import (
    Call,
    Node,
    Refused,
    Sample,
    ServiceError,
    SettableClock,
    Tick,
    WallClock,
)
from schemas import (
    Imu,
    LaserScan,
    Pose,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
    SetPoseRequest,
    SetPoseResponse,
    Twist,
    TwistStamped,
    Vector3,
)
from schemas.status import Clock as ClockMessage
from tests.conftest import loopback, wait_matched


@pytest.fixture
def pair(port):
    with (
        Node("server", loopback(listen_port=port), clock=SettableClock()) as server,
        Node("client", loopback(connect_port=port)) as client,
    ):
        yield server, client


def test_inputs_yield_samples_of_each_topic_with_their_key(pair):
    server, client = pair
    events = server.inputs(server.keys.scan, server.keys.imu_phone)
    wait_matched(
        client.session,
        [server.keys.scan.expr, server.keys.imu_phone.expr],
        "the server's subscribers",
    )
    client.publish(client.keys.imu_phone, Imu(stamp_ns=1))
    client.publish(client.keys.scan, LaserScan(stamp_ns=2))
    got = {}
    for event in events:
        match event:
            case Sample(key=key, message=Imu() | LaserScan() as message):
                got[key] = message.stamp_ns
        if len(got) == 2:
            break
    assert got == {"robot/imu/phone": 1, "robot/scan": 2}


def test_a_call_is_answered_from_the_loop(pair):
    server, client = pair
    events = server.inputs(server.keys.set_pose)

    def serve_one():
        for event in events:
            match event:
                case Call(request=SetPoseRequest()):
                    event.reply(SetPoseResponse(error="fine"))
                    return

    thread = threading.Thread(target=serve_one)
    thread.start()
    wait_matched(
        client.session, server.keys.set_pose.expr, "the server", queryables=True
    )
    response = client.call(client.keys.set_pose, SetPoseRequest(), timeout_s=5)
    thread.join(5)
    assert response.ok and response.error == "fine"


def test_a_request_no_robot_can_act_on_is_refused_before_the_loop(pair):
    server, client = pair
    events = server.inputs(server.keys.set_pose)
    wait_matched(
        client.session, server.keys.set_pose.expr, "the server", queryables=True
    )
    bad = SetPoseRequest(
        pose=PoseWithCovarianceStamped(
            pose=PoseWithCovariance(pose=Pose.planar(0.0, float("nan"), 0.0))
        )
    )
    with pytest.raises(ServiceError, match="BadRequest: pose.pose.pose.position.y"):
        client.call(client.keys.set_pose, bad, timeout_s=5)
    assert server.counters()["refused"] == 1
    # The loop never saw it: the next event is the good request.
    thread = threading.Thread(
        target=lambda: client.call(client.keys.set_pose, SetPoseRequest(), timeout_s=5)
    )
    thread.start()
    event = next(events)
    assert isinstance(event, Call) and event.request == SetPoseRequest()
    event.reply(SetPoseResponse())
    thread.join(5)


def test_a_command_no_robot_can_act_on_comes_out_as_refused(pair):
    server, client = pair
    events = server.inputs(server.keys.cmd_vel)
    wait_matched(client.session, server.keys.cmd_vel.expr, "the server's subscriber")
    client.publish(
        client.keys.cmd_vel, TwistStamped(twist=Twist(linear=Vector3(x=float("inf"))))
    )
    client.publish(client.keys.cmd_vel, TwistStamped(stamp_ns=7))
    first, second = next(events), next(events)
    assert first == Refused(
        key="robot/cmd_vel",
        problem="twist.linear.x: expected a finite number, got inf",
    )
    assert isinstance(second, Sample) and second.message.stamp_ns == 7
    assert server.counters()["refused"] == 1


def test_ticks_follow_the_nodes_clock_without_a_backlog(pair):
    server, _ = pair
    clock = server.clock
    assert isinstance(clock, SettableClock)
    events = server.inputs(tick_s=0.1)
    ticks = []

    def advance():
        for _ in range(5):
            clock.advance(100_000_000)
            server.wait(0.05)
        # A jump of 10 periods gives one tick, not ten.
        clock.advance(1_000_000_000)
        server.wait(0.3)
        server.stop()

    threading.Thread(target=advance).start()
    for event in events:
        if isinstance(event, Tick):
            ticks.append(event.now_ns)
    assert 4 <= len(ticks) <= 7
    assert ticks == sorted(ticks)
    assert ticks[-1] == 1_500_000_000


def test_stop_ends_the_loop(pair):
    server, _ = pair
    threading.Timer(0.2, server.stop).start()
    assert list(server.inputs(server.keys.scan)) == []


def test_publishing_the_wrong_type_is_refused(pair):
    _, client = pair
    with pytest.raises(TypeError, match="robot/scan carries LaserScan, got Imu"):
        client.publish(client.keys.scan, Imu())


def test_events_posted_from_another_thread_come_out_of_the_loop(pair):
    server, _ = pair
    events = server.inputs(server.keys.scan)
    threading.Thread(target=server.post, args=("from a reader thread",)).start()
    assert next(events) == "from a reader thread"


def test_ticks_can_follow_the_wall_clock_while_the_node_follows_sim_time(pair):
    server, _ = pair
    # The node's (settable) clock stands still; wall-clock ticks still come.
    events = server.inputs(tick_s=0.05, tick_clock=WallClock())
    ticks = [next(events) for _ in range(3)]
    assert all(isinstance(t, Tick) for t in ticks)
    assert server.clock.now_ns() == 0


def test_a_restarted_simulator_resets_the_followers_clock(port):
    with (
        Node("sim", loopback(listen_port=port)) as sim,
        Node("follower", loopback(connect_port=port), sim_time=True) as follower,
    ):
        wait_matched(sim.session, sim.keys.clock.expr, "the follower on the clock")
        ticks = follower.inputs(tick_s=0.1)
        for stamp in (5_000_000_000, 5_100_000_000):
            sim.publish(sim.keys.clock, ClockMessage(stamp_ns=stamp, run_id="first"))
        assert isinstance(next(ticks), Tick)

        def second_run():
            # A new run starts at zero: followers must not wait for it to pass 5 s.
            for stamp in range(0, 2_000_000_000, 50_000_000):
                sim.publish(
                    sim.keys.clock, ClockMessage(stamp_ns=stamp, run_id="second")
                )
                if sim.wait(0.02):
                    return

        threading.Thread(target=second_run, daemon=True).start()
        # Ticks of the first run may still be queued; the new run's follow.
        stamps = [next(ticks).now_ns for _ in range(4)]
        assert min(stamps) < 2_000_000_000, stamps
