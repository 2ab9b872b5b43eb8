"""The console node over real Zenoh on loopback and a real WebSocket client."""

from __future__ import annotations

import json
import queue
import threading
import time
import urllib.error
import urllib.request
import zlib
from contextlib import ExitStack

import numpy as np
import pytest
from websockets.sync.client import connect

from mecanav.runtime import Call
from schemas import (
    NavigateToPoseResponse,
    OccupancyGrid,
    OccupancyGridUpdate,
    Odometry,
    Pose,
    Pose2D,
    PoseWithCovariance,
)
from services.console.core.frames import unpack_frame
from tests.conftest import wait_matched
from tests.console.helpers import (
    publish_scene,
    robot_node,
    room_map,
    running_console,
)

pytestmark = pytest.mark.slow


class Page:
    """A WebSocket client that sorts what the console sends by kind."""

    def __init__(self, url: str) -> None:
        self._stack = ExitStack()
        self.ws = self._stack.enter_context(connect(url))
        self.grids: queue.Queue = queue.Queue()
        self.live: queue.Queue = queue.Queue()
        self.notices: queue.Queue = queue.Queue()
        self.hello: queue.Queue = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        try:
            for message in self.ws:
                if isinstance(message, bytes):
                    self.grids.put(unpack_frame(message))
                    continue
                data = json.loads(message)
                getattr(
                    self,
                    {"live": "live", "notice": "notices"}.get(data["kind"], "hello"),
                ).put(data)
        except Exception:  # noqa: BLE001 - the socket closed under the reader
            return

    def send(self, **command) -> None:
        self.ws.send(json.dumps(command))

    def close(self) -> None:
        self._stack.close()


def next_matching(q: queue.Queue, predicate, timeout_s: float = 10.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            item = q.get(timeout=max(0.01, deadline - time.monotonic()))
        except queue.Empty:
            break
        if predicate(item):
            return item
    raise AssertionError("nothing matching arrived")


@pytest.fixture
def console():
    with running_console() as running, robot_node(running) as node:
        yield running, node


def test_a_page_gets_the_map_whole_then_only_changed_tiles(console):
    running, node = console
    node.publish(node.keys.map, room_map())
    page = Page(running.ws_url)
    hello = page.hello.get(timeout=10)
    assert hello["robot"] == "robot" and hello["footprint"]["length_m"] == 0.4
    whole = next_matching(page.grids, lambda f: f.header["layer"] == "map")
    assert whole.header["full"] and (whole.header["width"], whole.header["height"]) == (
        256,
        192,
    )
    cells = np.frombuffer(zlib.decompress(whole.payload), np.int8).reshape(192, 256)
    np.testing.assert_array_equal(cells, room_map().cells_array)

    patch = np.full((3, 3), 100, np.int8)
    node.publish(
        node.keys.map_updates,
        OccupancyGridUpdate(x=100, y=70, width=3, height=3, cells=patch.tobytes()),
    )
    tile = next_matching(page.grids, lambda f: not f.header["full"])
    assert tile.header["layer"] == "map"
    assert tile.header["tiles"] == [{"x": 64, "y": 64, "w": 64, "h": 64}]
    page.close()


def test_a_page_that_joins_late_gets_the_map_as_it_stands(console):
    running, node = console
    node.publish(node.keys.map, room_map())
    first = Page(running.ws_url)
    next_matching(first.grids, lambda f: True)
    patch = np.zeros((1, 1), np.int8)
    node.publish(
        node.keys.map_updates,
        OccupancyGridUpdate(x=200, y=10, width=1, height=1, cells=patch.tobytes()),
    )
    next_matching(first.grids, lambda f: not f.header["full"])
    late = Page(running.ws_url)
    whole = next_matching(late.grids, lambda f: f.header["layer"] == "map")
    cells = np.frombuffer(zlib.decompress(whole.payload), np.int8).reshape(192, 256)
    assert whole.header["full"] and cells[10, 200] == 0
    first.close()
    late.close()


def test_the_live_frame_places_robot_scan_and_particles_in_the_map(console):
    running, node = console
    page = Page(running.ws_url)
    page.hello.get(timeout=10)
    publish_scene(node, x=1.0, y=0.5, yaw=0.3)
    live = next_matching(page.live, lambda f: f["robot"] and f["scan"] and f["plan"])
    robot = live["robot"]
    assert (robot["x"], robot["y"], robot["yaw"]) == pytest.approx((1.0, 0.5, 0.3))
    assert robot["source"] == "tf" and live["converged"] is True
    assert robot["std_xy_m"] == pytest.approx(0.1)
    scan = np.array(live["scan"]).reshape(-1, 2)
    # Every return lies 2 m from the laser, mounted 0.1 m behind base_link.
    laser = np.array([1.0 - 0.1 * np.cos(0.3), 0.5 - 0.1 * np.sin(0.3)])
    np.testing.assert_allclose(np.hypot(*(scan - laser).T), 2.0, atol=2e-3)
    assert len(live["particles"]) == 3 * 300
    assert live["nav"]["state"] == "following"
    alive = next_matching(page.live, lambda f: f["alive"])
    assert alive["alive"] == ["robot_side"]  # liveliness, the console itself left out
    page.close()


def test_with_odometry_alone_the_robot_is_drawn_in_the_odom_frame(console):
    running, node = console
    page = Page(running.ws_url)
    odom = Odometry(
        stamp_ns=time.time_ns(),
        frame_id="odom",
        pose=PoseWithCovariance(pose=Pose.planar(0.3, -0.2, 1.0)),
    )
    node.publish(node.keys.odom, odom)
    robot = next_matching(page.live, lambda f: f["robot"])["robot"]
    assert (robot["frame"], robot["source"]) == ("odom", "odom")
    assert (robot["x"], robot["y"], robot["yaw"]) == pytest.approx((0.3, -0.2, 1.0))
    page.close()


def test_a_page_from_another_origin_is_refused(console):
    running, _ = console
    from websockets.exceptions import InvalidStatus

    with (
        pytest.raises(InvalidStatus) as err,
        connect(running.ws_url, origin="http://evil.example"),
    ):
        pass
    assert err.value.response.status_code == 403


def test_the_costmaps_come_as_their_own_layers(console):
    running, node = console
    page = Page(running.ws_url)
    page.hello.get(timeout=10)
    costmap = OccupancyGrid.from_array(
        np.full((128, 128), 50, np.int8), frame_id="map", origin=Pose2D(x=-1.0)
    )
    node.publish(node.keys.costmap, costmap)
    local = OccupancyGrid.from_array(
        np.full((60, 60), 99, np.int8), frame_id="map", origin=Pose2D(x=0.5, y=0.5)
    )
    node.publish(node.keys.local_costmap, local)
    layers = {}
    while len(layers) < 2:
        frame = page.grids.get(timeout=10)
        layers[frame.header["layer"]] = frame
    assert layers["costmap"].header["width"] == 128
    assert layers["local_costmap"].header["origin"] == {"x": 0.5, "y": 0.5, "yaw": 0.0}
    cells = np.frombuffer(zlib.decompress(layers["local_costmap"].payload), np.int8)
    assert cells.size == 3600 and (cells == 99).all()
    page.close()


def test_a_scan_without_transforms_falls_back_on_the_pose_and_the_mount(console):
    running, node = console
    from tests.console.helpers import amcl_pose, ring_scan

    page = Page(running.ws_url)
    node.publish(node.keys.amcl_pose, amcl_pose(2.0, 0.0, 0.0))
    node.publish(node.keys.scan, ring_scan(1.0, beams=4))
    live = next_matching(page.live, lambda f: f["scan"])
    # Laser at (1.9, 0) turned by -90°: the beam at 0° points along -y.
    assert live["scan"][:2] == pytest.approx([1.9, -1.0], abs=1e-3)
    page.close()


def test_a_pose_estimate_from_the_page_is_published_as_initialpose(console):
    running, node = console
    got: queue.Queue = queue.Queue()
    node.subscribe(node.keys.initialpose, got.put)
    page = Page(running.ws_url)
    page.hello.get(timeout=10)
    page.send(op="set_pose", x=1.0, y=-2.0, yaw=1.0)
    pose = got.get(timeout=10)
    assert pose.pose.pose.to_2d().x == pytest.approx(1.0)
    assert pose.pose.pose.to_2d().yaw == pytest.approx(1.0)
    assert pose.pose.covariance[0] == pytest.approx(0.25)
    page.close()


def test_teleop_stops_with_a_zero_twist_when_the_page_disconnects(console):
    running, node = console
    got: queue.Queue = queue.Queue()
    node.subscribe(node.keys.cmd_vel, got.put)
    page = Page(running.ws_url)
    page.hello.get(timeout=10)
    page.send(op="teleop", vx=0.0, vy=1.0, wz=0.0)
    moving = next_matching(got, lambda m: m.twist.linear.y != 0)
    assert moving.twist.linear.y == pytest.approx(0.5)
    page.close()  # no stop sent: the tab went away
    next_matching(got, lambda m: m.twist.linear.y == 0)


def test_teleop_stops_when_the_page_falls_silent(console):
    running, node = console
    got: queue.Queue = queue.Queue()
    node.subscribe(node.keys.cmd_vel, got.put)
    page = Page(running.ws_url)
    page.hello.get(timeout=10)
    page.send(op="teleop", vx=1.0, vy=0.0, wz=0.0)
    next_matching(got, lambda m: m.twist.linear.x != 0)
    stop = next_matching(got, lambda m: m.twist.linear.x == 0, timeout_s=3)
    assert stop.twist.angular.z == 0
    page.close()


def test_with_sim_time_before_the_first_clock_the_page_is_live_and_can_drive():
    """Ticks run on the wall clock: a console following a simulator that has
    not started (or is paused) still greets pages, sends live frames and
    carries out teleop, stamped with the sim clock (still at 0); a stop goes
    out as a zero twist."""
    with running_console(sim_time=True) as running, robot_node(running) as node:
        got: queue.Queue = queue.Queue()
        node.subscribe(node.keys.cmd_vel, got.put)
        page = Page(running.ws_url)
        page.hello.get(timeout=10)
        assert page.live.get(timeout=10)["robot"] is None
        page.send(op="teleop", vx=1.0, vy=0.0, wz=0.0)
        moving = next_matching(got, lambda m: m.twist.linear.x != 0)
        assert moving.stamp_ns == 0
        page.send(op="stop")
        stop = next_matching(got, lambda m: m.twist.linear.x == 0)
        assert stop.stamp_ns == 0 and stop.twist.angular.z == 0
        page.close()


def test_a_goal_is_sent_to_navigate_and_its_answer_shown(console):
    running, node = console
    goals: queue.Queue = queue.Queue()

    def serve() -> None:
        for event in node.inputs(node.keys.navigate):
            match event:
                case Call(request=request):
                    goals.put(request)
                    event.reply(NavigateToPoseResponse(goal_id="g7"))

    threading.Thread(target=serve, daemon=True).start()
    page = Page(running.ws_url)
    page.hello.get(timeout=10)
    wait_matched(
        running.node.session,
        node.keys.navigate.expr,
        "the console to know of the navigate queryable",
        queryables=True,
    )
    page.send(op="goal", x=3.0, y=1.0, yaw=-1.0)
    request = goals.get(timeout=10)
    assert request.goal.pose.to_2d().x == pytest.approx(3.0)
    notice = next_matching(page.notices, lambda n: n.get("op") == "goal")
    assert notice["level"] == "info" and notice["response"]["goal_id"] == "g7"
    page.close()


def test_a_save_map_nobody_serves_comes_back_as_an_error(console):
    running, _ = console
    page = Page(running.ws_url)
    page.hello.get(timeout=10)
    page.send(op="save_map")
    notice = next_matching(page.notices, lambda n: n.get("op") == "save_map")
    assert notice["level"] == "error" and "nothing serves" in notice["text"]
    page.send(op="jump")
    bad = next_matching(page.notices, lambda n: n["level"] == "error")
    assert "expected a JSON command" in bad["text"]
    page.close()


def test_the_page_is_served_and_nothing_outside_its_folder(console):
    running, _ = console
    with urllib.request.urlopen(running.url, timeout=5) as response:
        html = response.read().decode()
    assert "<canvas" in html and "app.js" in html
    with urllib.request.urlopen(running.url + "app.js", timeout=5) as script:
        assert script.headers["Content-Type"].startswith("text/javascript")
    for path in ("nope.html", "../config.py", "%2e%2e/config.py"):
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(running.url + path, timeout=5)
        assert err.value.code == 404
        err.value.close()
