"""The console page in headless Chromium against the simulator and the real stack.

sim (lab world, firmware in the loop) + base_driver + lidar + imu_bridge +
fusion + amcl + planner + console, each its own process on private ports, at
2× real time; the test's node is the Zenoh router, follows the simulator's
clock and publishes the lab's map on the latched ``map`` key (as a map
server would). Through the page only, the test sets AMCL's pose with a drag,
sends a goal and drives with the keyboard, and checks each against what the
services and ``sim/truth`` say, in simulated time. The tests run in order on
one stack. Screenshots go to build/test-artifacts/console/sim_*.png.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import msgspec
import numpy as np
import pytest

from harness.sim_config import DRIVERS, run_config
from harness.stack import Part, Stack
from mecanav.mapfile import load_map, to_message
from mecanav.runtime import Node
from mecanav.se2 import wrap_angle
from services.sim.worlds import HERE
from tests.conftest import free_port, wait_until
from tests.console.browser import (
    chromium,
    console_errors,
    drag,
    needs_chromium,
    screen_of,
    screenshot,
    world_of,
)

pytestmark = [
    pytest.mark.slow,
    pytest.mark.timeout(240),
    needs_chromium,
    pytest.mark.needs_firmware,
]

pytest.importorskip("selenium.webdriver")

SPEED = 2.0
SERVICES = ("sim", *DRIVERS, "fusion", "amcl", "planner", "console")
LAB_MAP = HERE / "lab.yaml"
WALL_WAIT_S = 60.0
"""Generous wall-clock bound on each wait; what is asserted is in sim time."""


class Watch:
    """What the services say, in arrival order (Zenoh threads)."""

    def __init__(self, node: Node) -> None:
        self.lock = threading.Lock()
        self.truth, self.initialposes, self.amcl, self.nav = [], [], [], []
        for topic, store in (
            (node.keys.sim_truth, self.truth),
            (node.keys.initialpose, self.initialposes),
            (node.keys.amcl_pose, self.amcl),
            (node.keys.nav_status, self.nav),
        ):
            node.subscribe(topic, lambda m, store=store: self._add(store, m))
        self.amcl_at_estimate: list[int] = []
        """How many AMCL estimates had come when each initialpose came."""

    def _add(self, store: list, message) -> None:
        with self.lock:
            if store is self.initialposes:
                self.amcl_at_estimate.append(len(self.amcl))
            store.append(message)

    def amcl_since_estimate(self) -> list:
        """AMCL's estimates that came after the last initialpose."""
        with self.lock:
            if not self.amcl_at_estimate:
                return []
            return self.amcl[self.amcl_at_estimate[-1] :]

    def copy(self, store: list) -> list:
        with self.lock:
            return list(store)

    def latest(self, store: list):
        with self.lock:
            return store[-1] if store else None


@dataclass
class Session:
    stack: Stack
    driver: object
    watch: Watch
    estimate: object = None
    """The page's pose estimate, once the pose test has sent it."""
    estimate_updates: int = 0
    """AMCL's estimates since it, when the pose test ended."""

    def wait(self, what: str, ready, timeout_s: float = WALL_WAIT_S):
        """The first truthy ``ready()``, polled; fails with the services' logs."""
        return wait_until(
            what,
            ready,
            timeout_s,
            poll_s=0.05,
            check=self.stack.check,
            details=self.stack.logs,
        )

    def truth_pose(self):
        return self.watch.latest(self.watch.truth).pose.pose.to_2d()


def speed_of(truth) -> tuple[float, float]:
    """|v| (m/s) and |wz| (rad/s) of a sim/truth message."""
    t = truth.twist.twist
    return math.hypot(t.linear.x, t.linear.y), abs(t.angular.z)


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("console_sim")
    config_path = run_config(run_dir, free_port(), world="lab", speed=SPEED)
    data = msgspec.toml.decode(config_path.read_bytes())
    port = free_port()
    data["console"] = {"host": "127.0.0.1", "port": port}
    config_path.write_bytes(msgspec.toml.encode(data))
    parts = [Part(service) for service in SERVICES]
    with Stack(
        parts, log_dir=run_dir, config=config_path, sim_time=True, own_router=True
    ) as stack:
        node = stack.node
        node.publish(node.keys.map, to_message(load_map(LAB_MAP), frame_id="map"))
        watch = Watch(node)
        driver = chromium(run_dir / "chromium-profile")
        try:
            driver.get(f"http://127.0.0.1:{port}/")
            run = Session(stack, driver, watch)
            run.wait(
                "the page shows the map, the robot and its scan",
                lambda: driver.execute_script(
                    "return !!(consoleState.layers.map && consoleState.live"
                    " && consoleState.live.robot && consoleState.live.scan)"
                ),
            )
            yield run
        finally:
            driver.quit()


def test_the_page_loads_without_console_errors_and_lists_the_services(session):
    driver = session.driver
    alive = session.wait(
        "the page lists the services alive",
        lambda: driver.execute_script(
            "return consoleState.live && consoleState.live.alive"
        ),
    )
    assert set(SERVICES) - {"console"} <= set(alive)
    assert console_errors(driver) == []


def test_the_map_and_the_robot_appear(session):
    """The lab's map as loaded (180 × 140 cells of 5 cm), the robot drawn
    from the transform tree near the world's start (1, 1), and the map's
    free cells, walls and the robot's footprint in the screenshot."""
    driver = session.driver
    grid = load_map(LAB_MAP)
    layer = driver.execute_script(
        "const m = consoleState.layers.map; return [m.width, m.height, m.resolution_m]"
    )
    assert layer == [grid.cells.shape[1], grid.cells.shape[0], grid.resolution_m]
    robot = driver.execute_script("return consoleState.live.robot")
    assert robot["frame"] == "map" and robot["source"] == "tf"
    image = screenshot(driver, "sim_map_and_robot")
    free = np.all(image >= 250, axis=2).sum()
    walls = np.all(image <= 10, axis=2).sum()
    robot_blue = (
        (image[..., 2] > 150) & (image[..., 0] < 120) & (image[..., 1] < 170)
    ).sum()
    assert free > 50_000, "the free cells of the map are not drawn"
    assert walls > 1_000, "the walls of the map are not drawn"
    assert robot_blue > 20, "the robot's footprint is not drawn"


def test_a_pose_estimate_drag_moves_amcl_to_that_pose(session):
    """A drag from the robot's true position along its true heading sends
    that pose on ``initialpose``. AMCL restarts there: its ``amcl/pose``
    lies near the truth, and the page draws the robot (map→base_link through
    AMCL's map→odom) at that estimate."""
    from selenium.webdriver.common.by import By

    driver, watch = session.driver, session.watch
    truth = session.truth_pose()
    sent_before = len(watch.copy(watch.initialposes))
    driver.find_element(By.CSS_SELECTOR, "button[data-mode=pose]").click()
    start = screen_of(driver, truth.x, truth.y)
    drag(driver, start, (60 * math.cos(truth.yaw), -60 * math.sin(truth.yaw)))
    expected = world_of(driver, *start)
    scale = driver.execute_script("return consoleView.view.scale")
    sent = session.wait(
        "an initialpose from the page",
        lambda: watch.copy(watch.initialposes)[sent_before:],
    )
    assert len(sent) == 1
    estimate = sent[0]
    pose = estimate.pose.pose.to_2d()
    assert estimate.frame_id == "map"
    assert pose.x == pytest.approx(expected[0], abs=2 / scale)
    assert pose.y == pytest.approx(expected[1], abs=2 / scale)
    assert abs(wrap_angle(pose.yaw - truth.yaw)) < 0.05
    session.estimate = estimate

    # AMCL restarts on its next scan (a forced update, as amcl does) and
    # publishes the estimate; one update from rviz's spread (0.5 m, 15°) puts
    # it within 0.2 m and 0.15 rad of the truth. (An estimate from a scan
    # weighed before the restart may come first.)
    def amcl_near_the_truth():
        since = watch.amcl_since_estimate()
        if not since:
            return None
        p, t = since[-1].pose.pose.to_2d(), session.truth_pose()
        return math.hypot(p.x - t.x, p.y - t.y) < 0.2 and (
            abs(wrap_angle(p.yaw - t.yaw)) < 0.15
        )

    session.wait("AMCL's estimate where the page put it", amcl_near_the_truth)

    def drawn_at_amcls_estimate():
        robot = driver.execute_script("return consoleState.live.robot")
        amcl = watch.amcl_since_estimate()[-1].pose.pose.to_2d()
        return (
            robot["source"] == "tf"
            and math.hypot(robot["x"] - amcl.x, robot["y"] - amcl.y) < 0.05
            and abs(wrap_angle(robot["yaw"] - amcl.yaw)) < 0.05
        )

    # The page draws the robot through AMCL's map→odom.
    session.wait("the robot drawn at AMCL's estimate", drawn_at_amcls_estimate)
    session.estimate_updates = len(watch.amcl_since_estimate())
    screenshot(driver, "sim_pose_estimate")


def test_a_goal_drag_makes_the_robot_drive_towards_it(session):
    """A goal 1.5 m ahead in free space: the planner takes it and within 15 s
    of sim time the true robot is 0.4 m closer, and AMCL's estimates follow
    it; Cancel goal stops it."""
    from selenium.webdriver.common.by import By

    driver, watch, node = session.driver, session.watch, session.stack.node
    # The planner drives only on a pose amcl calls converged (NotLocalized
    # otherwise, which the page shows): after the pose estimate, it settles
    # at rest within a few scans.
    localization = node.latest(node.keys.localization)
    session.wait(
        "amcl converged",
        lambda: localization.value and localization.value.state == "converged",
    )
    truth = session.truth_pose()
    goal = (truth.x + 1.5, truth.y)
    before_m = math.hypot(goal[0] - truth.x, goal[1] - truth.y)
    driver.find_element(By.CSS_SELECTOR, "button[data-mode=goal]").click()
    drag(driver, screen_of(driver, *goal), (60, 0))
    started_ns = node.clock.now_ns()
    status = session.wait(
        "the planner follows the page's goal",
        lambda: next(
            (
                s
                for s in reversed(watch.copy(watch.nav))
                if s.goal_id and s.state in ("planning", "following", "rotating")
            ),
            None,
        ),
    )
    target = status.goal.to_2d()
    scale = driver.execute_script("return consoleView.view.scale")
    assert target.x == pytest.approx(goal[0], abs=2 / scale)
    assert target.y == pytest.approx(goal[1], abs=2 / scale)

    def closer():
        now = watch.latest(watch.truth)
        p = now.pose.pose.to_2d()
        return (
            now if math.hypot(goal[0] - p.x, goal[1] - p.y) < before_m - 0.4 else None
        )

    reached = session.wait("the robot 0.4 m closer to the goal", closer)
    assert reached.stamp_ns - started_ns < 15e9
    # AMCL, restarted at the page's estimate, tracks the robot as it moves
    # (it updates every 0.2 m, on scans whose odometry has arrived).
    assert session.estimate is not None, "the pose test did not run first"
    driven_from = session.estimate_updates

    def amcl_updates():
        return watch.amcl_since_estimate()[driven_from:]

    updates = session.wait("AMCL estimates while the robot drives", amcl_updates)
    truths = watch.copy(watch.truth)
    stamps = np.array([m.stamp_ns for m in truths])
    for update in updates:
        p = update.pose.pose.to_2d()
        nearest = truths[int(np.abs(stamps - update.stamp_ns).argmin())]
        t = nearest.pose.pose.to_2d()
        assert math.hypot(p.x - t.x, p.y - t.y) < 0.15, (p, t)
        assert abs(wrap_angle(p.yaw - t.yaw)) < 0.1
    driver.find_element(By.ID, "cancel").click()
    session.wait(
        "the goal cancelled (or reached first)",
        lambda: watch.latest(watch.nav).state in ("cancelled", "succeeded"),
    )
    session.wait(
        "the robot at rest after the cancel",
        lambda: max(speed_of(watch.latest(watch.truth))) < 0.01,
    )


def test_releasing_teleop_stops_the_robot_within_half_a_second(session):
    """Hold W: the robot drives forward; release: sim/truth's twist is ~0
    (< 1 cm/s, < 0.01 rad/s) within 0.5 s of sim time, and stays so."""
    from selenium.webdriver.common.action_chains import ActionChains

    driver, watch, node = session.driver, session.watch, session.stack.node
    ActionChains(driver).key_down("w").perform()
    try:
        session.wait(
            "the robot driving forward under teleop",
            lambda: watch.latest(watch.truth).twist.twist.linear.x > 0.1,
        )
    finally:
        released_ns = node.clock.now_ns()
        ActionChains(driver).key_up("w").perform()
    session.wait(
        "1 s of sim time after the release",
        lambda: watch.latest(watch.truth).stamp_ns > released_ns + 1e9,
    )
    after = [m for m in watch.copy(watch.truth) if m.stamp_ns > released_ns]
    still = [max(speed_of(m)) < 0.01 for m in after]
    assert any(still), "the robot never stopped"
    first = still.index(True)
    stopped_s = (after[first].stamp_ns - released_ns) / 1e9
    assert stopped_s < 0.5, stopped_s
    assert all(still[first:]), "the robot moved again after stopping"
    screenshot(driver, "sim_teleop_released")


def test_no_console_errors_after_all_the_tools_were_used(session):
    assert console_errors(session.driver) == []
    session.stack.check()
