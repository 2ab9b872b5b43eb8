"""The planner node over real Zenoh on loopback: navigate, plan, drive, cancel."""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from mecanav.config import MecanavConfig
from mecanav.geometry import Transform
from mecanav.runtime import Node, Sample, ServiceError, WallClock
from mecanav.se2 import Pose2, Twist2
from schemas import (
    CancelRequest,
    LaserScan,
    Localization,
    NavigateToPoseRequest,
    NavResult,
    NavStatus,
    OccupancyGrid,
    Odometry,
    Path,
    Pose,
    PoseStamped,
    TwistStamped,
)
from schemas.geometry import Quaternion, Twist, TwistWithCovariance, Vector3
from services.planner.core.rollout import rollout
from services.planner.node import run
from tests.conftest import REPO, loopback, wait_matched, wait_until


class FakeLocalizer:
    """Says what a localizer knows on ``localization`` at 10 Hz: converged
    unless told otherwise (``state``), silent once ``silent`` is set."""

    def __init__(self, node: Node) -> None:
        self.node = node
        self.state = "converged"
        self.silent = threading.Event()
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def close(self) -> None:
        """Stop publishing before the node's session closes."""
        self.done.set()
        self.thread.join(5)

    def _loop(self) -> None:
        while not self.done.wait(0.1):
            if not self.silent.is_set():
                self.node.publish(
                    self.node.keys.localization,
                    Localization(
                        stamp_ns=time.time_ns(),
                        frame_id="map",
                        source="test",
                        state=self.state,
                        message=self.state,
                    ),
                )


FAKE_BASE = "fake-base"


@pytest.fixture
def rig(port):
    """The planner node, and a client that is the robot's base and localizer."""
    with (
        Node("planner", loopback(listen_port=port)) as server,
        Node("client", loopback(connect_port=port)) as client,
    ):
        thread = threading.Thread(target=run, args=(MecanavConfig(), server))
        thread.start()
        localizer = FakeLocalizer(client)
        client.wait(0.5)
        try:
            yield client, localizer
        finally:
            localizer.close()
            server.stop()
            thread.join(10)
            # A fake base publishing while the client undeclares would raise.
            client.stop()
            for other in threading.enumerate():
                if other.name == FAKE_BASE:
                    other.join(5)


@pytest.fixture
def planner_and_client(rig):
    return rig[0]


def room_map() -> OccupancyGrid:
    cells = np.zeros((100, 120), dtype=np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = 100
    cells[40:60, 80:85] = 100
    return OccupancyGrid.from_array(cells, frame_id="map", resolution_m=0.05)


def navigate(client, x, y, yaw=0.0):
    request = NavigateToPoseRequest(
        goal=PoseStamped(frame_id="map", pose=Pose.planar(x, y, yaw))
    )
    return client.call(client.keys.navigate, request, timeout_s=5)


def until(events, predicate, timeout_s=20.0):
    """The first event message satisfying ``predicate`` (fails after a timeout)."""
    deadline = time.monotonic() + timeout_s
    for event in events:
        if isinstance(event, Sample) and predicate(event.message):
            return event.message
        assert time.monotonic() < deadline, "timed out waiting for a message"
    raise AssertionError("the event stream ended")


def test_navigate_plans_drives_and_cancels(planner_and_client):
    client = planner_and_client
    keys = client.keys
    with pytest.raises(ServiceError, match="NoMap"):
        navigate(client, 3.0, 1.0)

    events = client.inputs(keys.plan, keys.cmd_vel, keys.nav_status, keys.nav_result)
    client.publish(keys.map, room_map())
    client.publish_transform("map", "odom", Transform.identity(), 0, static=True)
    client.publish_transform(
        "odom", "base_link", Transform.planar(1.0, 1.0, 0.0), 0, static=True
    )
    deadline = time.monotonic() + 10
    while True:
        try:
            navigate(client, 5.0, 2.5)  # behind the box: no straight line
            break
        except ServiceError as err:
            assert "NoMap" in str(err) and time.monotonic() < deadline
            client.wait(0.2)
    with pytest.raises(ServiceError, match="GoalOccupied"):
        navigate(client, 4.1, 2.5)  # inside the box
    # Requests that would drive aimlessly or crash are refused with the reason:
    # values no goal can have at the node's door (BadRequest, the field named),
    # tolerances the planner cannot meet by the planner (BadGoal).
    nan = float("nan")
    for goal, tolerances, says in (
        (Pose.planar(nan, 2.5, 0.0), {}, "BadRequest.*goal.pose.position.x.*finite"),
        (
            Pose(position=Vector3(x=5.0, y=2.5), orientation=Quaternion(w=0.0)),
            {},
            "BadRequest.*goal.pose.orientation.*rotation",
        ),
        (
            Pose(position=Vector3(x=5.0, y=2.5), orientation=Quaternion(z=nan, w=1)),
            {},
            "BadRequest.*goal.pose.orientation.*rotation",
        ),
        (Pose.planar(1e7, 2.5, 0.0), {}, "BadRequest.*position.x.*within"),
        (
            Pose.planar(5.0, 2.5, 0.0),
            {"xy_tolerance_m": -1.0},
            "BadGoal.*0 <= xy_tolerance_m <= 10",
        ),
        (
            Pose.planar(5.0, 2.5, 0.0),
            {"yaw_tolerance_rad": 1e12},
            "BadGoal.*0 <= yaw_tolerance_rad <= 3.14159",
        ),
        (
            Pose.planar(5.0, 2.5, 0.0),
            {"yaw_tolerance_rad": float("inf")},
            "BadRequest.*yaw_tolerance_rad.*finite",
        ),
    ):
        request = NavigateToPoseRequest(
            goal=PoseStamped(frame_id="map", pose=goal), **tolerances
        )
        with pytest.raises(ServiceError, match=says):
            client.call(keys.navigate, request, timeout_s=5)

    plan = until(events, lambda m: isinstance(m, Path))
    poses = plan.poses_array
    assert poses[0, :2] == pytest.approx([1.0, 1.0], abs=1e-6)
    assert poses[-1, :2] == pytest.approx([5.0, 2.5], abs=1e-6)
    # Around the box (x 4.0..4.25, y 2.0..3.0), never through it.
    inside = (poses[:, 0] > 3.8) & (poses[:, 0] < 4.45) & (poses[:, 1] > 1.8)
    assert not (inside & (poses[:, 1] < 3.2)).any()
    cmd = until(events, lambda m: isinstance(m, TwistStamped) and m.twist.linear.x > 0)
    assert cmd.frame_id == "base_link"
    status = until(events, lambda m: isinstance(m, NavStatus) and m.goal_id)
    assert status.state == "following"
    assert status.distance_remaining_m > 3.0

    response = client.call(keys.cancel, CancelRequest(), timeout_s=5)
    assert response.ok
    result = until(events, lambda m: isinstance(m, NavResult))
    assert result.state == "cancelled" and result.goal_id == status.goal_id
    assert result.final_error_m > 3.0


class FakeBase:
    """A perfect holonomic base on the client node: integrates cmd_vel at 50 Hz,
    publishes odom -> base_link and odometry stamped with the wall clock."""

    def __init__(self, node: Node, x: float, y: float, yaw: float) -> None:
        self.node = node
        self.pose = np.array([x, y, yaw])
        self.command = np.zeros(3)
        self.silent = threading.Event()  # set: odometry stops (a stalled Pi)
        node.subscribe(node.keys.cmd_vel, self._on_cmd)
        self.thread = threading.Thread(target=self._loop, name=FAKE_BASE, daemon=True)

    def _on_cmd(self, msg: TwistStamped) -> None:
        t = msg.twist
        self.command = np.array([t.linear.x, t.linear.y, t.angular.z])

    def _loop(self) -> None:
        clock, dt = WallClock(), 0.02
        while not self.node.wait(dt):
            if self.silent.is_set():
                continue
            u = self.command.copy()
            self.pose = rollout(Pose2(*self.pose), u[None, :], np.array([dt]))[0, 0]
            now = clock.now_ns()
            x, y, yaw = (float(v) for v in self.pose)
            self.node.publish_transform(
                "odom", "base_link", Transform.planar(x, y, yaw), now
            )
            twist = Twist(linear=Vector3(x=u[0], y=u[1]), angular=Vector3(z=u[2]))
            self.node.publish(
                self.node.keys.odom,
                Odometry(
                    stamp_ns=now,
                    frame_id="odom",
                    twist=TwistWithCovariance(twist=twist),
                ),
            )


def test_drives_a_fake_base_to_the_goal_pose(planner_and_client):
    client = planner_and_client
    keys = client.keys
    events = client.inputs(keys.nav_result)
    base = FakeBase(client, 1.0, 1.0, 0.0)
    client.publish(keys.map, room_map())
    client.publish_transform("map", "odom", Transform.identity(), 0, static=True)
    base.thread.start()
    deadline = time.monotonic() + 10
    while True:
        try:
            navigate(client, 2.2, 1.8, yaw=1.5)
            break
        except ServiceError as err:
            assert "NoMap" in str(err) and time.monotonic() < deadline
            client.wait(0.2)
    result = until(events, lambda m: isinstance(m, NavResult), timeout_s=40)
    assert result.state == "succeeded", result.message
    assert result.final_error_m <= 0.05
    assert abs(result.final_yaw_error_rad) <= np.radians(3)


def test_without_a_pose_at_its_time_the_planner_holds_still_and_says_behind(
    planner_and_client,
):
    client = planner_and_client
    keys = client.keys
    events = client.inputs(keys.nav_result, keys.status("planner"), keys.cmd_vel)
    base = start_base_on_the_room(client)
    deadline = time.monotonic() + 10
    while True:
        try:
            navigate(client, 4.5, 1.0)
            break
        except ServiceError as err:
            assert "NoMap" in str(err) and time.monotonic() < deadline
            client.wait(0.2)
    until(events, lambda m: isinstance(m, TwistStamped) and m.twist.linear.x > 0.05)
    base.silent.set()
    status = until(events, lambda m: getattr(m, "service", "") == "planner"
                   and m.message.startswith("behind"))  # fmt: skip
    assert status.level == "warn" and status.values["poseless_ticks"] >= 1
    command = until(events, lambda m: isinstance(m, TwistStamped))
    assert (command.twist.linear.x, command.twist.linear.y) == (0.0, 0.0)
    base.silent.clear()
    result = until(events, lambda m: isinstance(m, NavResult), timeout_s=40)
    assert result.state == "succeeded", result.message


def navigate_once_the_map_is_in(client, x, y, yaw=0.0):
    deadline = time.monotonic() + 10
    while True:
        try:
            return navigate(client, x, y, yaw)
        except ServiceError as err:
            if "NoMap" not in str(err) or time.monotonic() > deadline:
                raise
            client.wait(0.2)


def test_a_goal_waits_for_a_converged_localization_and_ends_when_it_is_lost(rig):
    client, localizer = rig
    keys = client.keys
    events = client.inputs(keys.nav_result, keys.status("planner"), keys.cmd_vel)
    base = start_base_on_the_room(client)
    localizer.state = "ambiguous"
    client.wait(0.3)
    with pytest.raises(ServiceError, match="NotLocalized.*localization is ambiguous"):
        navigate_once_the_map_is_in(client, 4.5, 1.0)
    # The goal topic makes the same checks, and drives nothing.
    client.publish(keys.goal, PoseStamped(frame_id="map", pose=Pose.planar(4.5, 1, 0)))
    client.wait(0.5)
    assert base.command.tolist() == [0.0, 0.0, 0.0]
    localizer.silent.set()
    client.wait(2.5)
    with pytest.raises(ServiceError, match="NotLocalized.*silent for"):
        navigate(client, 4.5, 1.0)
    localizer.silent.clear()
    localizer.state = "converged"
    client.wait(0.3)
    navigate(client, 4.5, 1.0)
    until(events, lambda m: isinstance(m, TwistStamped) and m.twist.linear.x > 0.05)

    # A dip (the fit fell as someone walked past): hold still, then drive on.
    localizer.state = "localizing"
    status = until(events, lambda m: getattr(m, "service", "") == "planner"
                   and m.message.startswith("holding still"))  # fmt: skip
    assert status.level == "warn"
    command = until(events, lambda m: isinstance(m, TwistStamped))
    assert (command.twist.linear.x, command.twist.linear.y) == (0.0, 0.0)
    localizer.state = "converged"
    until(events, lambda m: isinstance(m, TwistStamped) and m.twist.linear.x > 0.05)

    # Lost: the goal ends at once, the base is stopped.
    localizer.state = "lost"
    result = until(events, lambda m: isinstance(m, NavResult))
    assert result.state == "failed" and result.error_code == "NotLocalized"
    assert "lost" in result.message
    client.wait(0.3)
    assert base.command.tolist() == [0.0, 0.0, 0.0]  # stopped, and left so
    assert base.pose[0] < 4.0  # it did not get there


def test_a_goal_ends_when_localization_stays_unsure_past_its_grace(rig):
    client, localizer = rig
    keys = client.keys
    events = client.inputs(keys.nav_result, keys.cmd_vel)
    start_base_on_the_room(client)
    navigate_once_the_map_is_in(client, 4.5, 1.0)
    until(events, lambda m: isinstance(m, TwistStamped) and m.twist.linear.x > 0.05)
    localizer.state = "localizing"
    began = time.monotonic()
    result = until(events, lambda m: isinstance(m, NavResult), timeout_s=10)
    grace = MecanavConfig().planner.localization.grace_s
    assert time.monotonic() - began >= grace - 0.5
    assert result.error_code == "NotLocalized" and "more than" in result.message


def mecanav_goal(port: int, *args: str) -> subprocess.CompletedProcess:
    """``mecanav goal ...`` as a user runs it, connected to the test's peer."""
    return subprocess.run(
        [sys.executable, "-m", "mecanav", "goal", *args, "--mode", "client"]
        + ["--connect", f"tcp/127.0.0.1:{port}", "--no-multicast"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=90,
    )


def start_base_on_the_room(client: Node) -> FakeBase:
    """A base at (1, 1) in ``room_map``, with the map and map -> odom."""
    base = FakeBase(client, 1.0, 1.0, 0.0)
    client.publish(client.keys.map, room_map())
    client.publish_transform("map", "odom", Transform.identity(), 0, static=True)
    base.thread.start()
    return base


@pytest.mark.slow
@pytest.mark.timeout(120)
def test_goal_waypoints_drive_the_base_through_each_in_turn(
    planner_and_client, port, tmp_path
):
    client = planner_and_client
    base = start_base_on_the_room(client)
    waypoints = tmp_path / "route.toml"
    waypoints.write_text(
        "[[waypoints]]\nx = 2.0\ny = 1.0\nyaw_deg = 90\n\n"
        "[[waypoints]]\nx = 2.0\ny = 2.0\nyaw_deg = 180\nxy_tolerance_m = 0.05\n"
    )
    done = mecanav_goal(port, "--waypoints", str(waypoints))
    assert done.returncode == 0, done.stdout + done.stderr
    ends = [line.split(":")[0] for line in done.stdout.splitlines() if "ed:" in line]
    assert ends == [
        "goal 1/2 succeeded",
        "goal 2/2 succeeded",
    ], done.stdout
    x, y, yaw = base.pose
    assert np.hypot(x - 2.0, y - 2.0) <= 0.05
    assert abs((yaw - np.pi + np.pi) % (2 * np.pi) - np.pi) <= np.radians(3)


@pytest.mark.slow
@pytest.mark.timeout(60)
def test_goal_into_an_obstacle_says_why_and_exits_1(planner_and_client, port):
    start_base_on_the_room(planner_and_client)
    deadline = time.monotonic() + 10
    while True:  # until the planner has the map
        done = mecanav_goal(port, "4.1", "2.5", "0", "--wait")
        if "NoMap" not in done.stderr or time.monotonic() > deadline:
            break
    assert done.returncode == 1, done.stdout + done.stderr
    assert "GoalOccupied" in done.stderr


def test_goal_with_no_planner_running_exits_3(port):
    with Node("router", loopback(listen_port=port)):
        done = mecanav_goal(port, "1", "2", "90")
    assert done.returncode == 3, done.stdout + done.stderr
    assert "is that service running" in done.stderr


def test_the_clearing_recovery_forgets_scan_marks_in_both_costmaps(port):
    """move_base's clear_costmap_recovery: marks a poor pose left in the global
    costmap (on the stack: a goal refused as occupied) go with the local ones;
    the map's own walls stay."""
    from services.planner.core import LETHAL, NavProgress, NavState, NavStep, Scan
    from services.planner.node import Planner

    with Node("planner", loopback(listen_port=port)) as node:
        planner = Planner(MecanavConfig(), node)
        planner.on_map(room_map())
        scan = Scan(
            ranges_m=np.array([1.0]),
            angles_rad=np.array([0.0]),
            range_min_m=0.1,
            range_max_m=8.0,
        )
        laser = Pose2(2.0, 2.5, 0.0)
        planner.costmaps.global_costmap.update_scan(scan, laser)
        planner.costmaps.local.update_pose(laser)
        planner.costmaps.local.update_scan(scan, laser)
        mark = (np.array([3.0]), np.array([2.5]))
        wall = (np.array([4.1]), np.array([2.5]))  # cells[40:60, 80:85]
        assert planner.costmaps.global_costmap.costmap().cost_at(*mark)[0] == LETHAL
        assert planner.costmaps.local.costmap().cost_at(*mark)[0] == LETHAL
        step = NavStep(
            command=Twist2(),
            status=NavProgress(state=NavState.RECOVERING),
            clear_local_costmap=True,
        )
        planner.apply(step, 0)
        assert planner.costmaps.global_costmap.costmap().cost_at(*mark)[0] < LETHAL
        assert planner.costmaps.local.costmap().cost_at(*mark)[0] < LETHAL
        assert planner.costmaps.global_costmap.costmap().cost_at(*wall)[0] == LETHAL
        planner.background.close()


def test_the_monitor_checks_a_command_against_the_newest_scan_not_the_inboxs(port):
    """A loop running behind has scans waiting in its inbox; the collision
    monitor must still see the newest one (soak contacts: a burst of catch-up
    commands was checked against scans from before a person walked up)."""
    from services.planner.node import Planner

    with (
        Node("planner", loopback(listen_port=port)) as node,
        Node("client", loopback(connect_port=port)) as client,
    ):
        planner = Planner(MecanavConfig(), node)
        commands = client.inputs(client.keys.cmd_vel)
        wait_matched(
            node.session, node.keys.cmd_vel.expr, "the client's cmd_vel subscriber"
        )
        wait_matched(
            client.session, client.keys.scan.expr, "the planner's scan subscriber"
        )
        ahead = Twist2(0.3, 0.0, 0.0)
        planner.command(ahead, 0)
        free = until(commands, lambda m: isinstance(m, TwistStamped))
        assert free.twist.linear.x == pytest.approx(0.3)
        # A point 0.3 m ahead of base_link: the laser sits 0.1 m behind the
        # centre turned by -90°, so it sees it 0.4 m away at +90°.
        angles = np.linspace(-np.pi, np.pi, 360, endpoint=False)
        ranges = np.where(np.abs(angles - np.pi / 2) < 0.02, 0.4, np.inf)
        client.publish(
            client.keys.scan,
            LaserScan(
                stamp_ns=1,
                angle_min=-np.pi,
                angle_increment=2 * np.pi / 360,
                range_min=0.1,
                range_max=8.0,
                ranges=ranges.astype(np.float32).tobytes(),
            ),
        )
        wait_until(
            "the scan to reach the holder",
            lambda: planner.newest_scan.value is not None,
            10.0,
        )
        planner.command(ahead, 0)
        stopped = until(commands, lambda m: isinstance(m, TwistStamped))
        assert stopped.twist.linear.x == 0.0
        planner.background.close()
