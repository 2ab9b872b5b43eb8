"""The console page in headless Chromium, fed by a robot-side node in the test.

The test publishes what the page draws itself (map, tf, pose, scan,
particles, plan, nav status) and plays the services the page talks to (it
receives ``initialpose`` and ``cmd_vel`` and answers navigate-to-pose), so
each tool's message can be checked exactly; test_console_sim.py runs the page
against the simulator and the real services. Screenshots go to
build/test-artifacts/console/.
"""

from __future__ import annotations

import math
import queue
import threading
import time

import numpy as np
import pytest

from mecanav.runtime import Call
from schemas import NavigateToPoseResponse, OccupancyGrid
from tests.console.browser import (
    ARTIFACTS,
    chromium,
    drag,
    needs_chromium,
    painted,
    screen_of,
    wait_until,
)
from tests.console.helpers import publish_scene, robot_node, room_map, running_console

pytestmark = [pytest.mark.slow, needs_chromium]

webdriver = pytest.importorskip("selenium.webdriver")


class Robot:
    """The robot side: publishes the scene, records what the console sends."""

    def __init__(self, node) -> None:
        self.node = node
        self.initialposes: queue.Queue = queue.Queue()
        self.cmd_vels: queue.Queue = queue.Queue()
        self.goals: queue.Queue = queue.Queue()
        node.subscribe(node.keys.initialpose, self.initialposes.put)
        node.subscribe(node.keys.cmd_vel, self.cmd_vels.put)
        self._threads = [
            threading.Thread(target=self._publish, daemon=True),
            threading.Thread(target=self._serve, daemon=True),
        ]
        for thread in self._threads:
            thread.start()

    def _publish(self) -> None:
        while not self.node.wait(0.2):
            publish_scene(self.node)

    def _serve(self) -> None:
        for event in self.node.inputs(self.node.keys.navigate):
            match event:
                case Call(request=request):
                    self.goals.put(request)
                    event.reply(NavigateToPoseResponse(goal_id="goal-1"))


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    with running_console() as console, robot_node(console) as node:
        node.publish(node.keys.map, room_map())
        node.publish(node.keys.costmap, inflated(room_map()))
        robot = Robot(node)
        driver = chromium(tmp_path_factory.mktemp("chromium-profile"))
        try:
            driver.get(console.url)
            wait_until(
                driver,
                "return !!(consoleState.layers.map && consoleState.live"
                " && consoleState.live.robot && consoleState.live.scan)",
            )
            yield driver, robot
        finally:
            driver.quit()


def inflated(grid: OccupancyGrid) -> OccupancyGrid:
    """A costmap of ``grid``: lethal walls, a band of cost 60 inside them."""
    cells = np.where(grid.cells_array == 100, 100, 0).astype(np.int8)
    cells[1:6, 1:-1] = np.maximum(cells[1:6, 1:-1], 60)
    cells[-6:-1, 1:-1] = np.maximum(cells[-6:-1, 1:-1], 60)
    return OccupancyGrid.from_array(
        cells, frame_id="map", resolution_m=grid.resolution_m, origin=grid.origin
    )


def latest_after(q: queue.Queue, predicate, timeout_s: float = 5.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            item = q.get(timeout=max(0.01, deadline - time.monotonic()))
        except queue.Empty:
            break
        if predicate(item):
            return item
    raise AssertionError("no matching message arrived")


def test_the_page_loads_without_console_errors(page):
    driver, _ = page
    errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    assert errors == []
    assert driver.execute_script("return consoleState.errors") == []


def test_the_map_and_the_robot_appear(page):
    driver, _ = page
    grid = driver.execute_script(
        "const m = consoleState.layers.map; return [m.width, m.height]"
    )
    assert grid == [256, 192]
    robot = driver.execute_script("return consoleState.live.robot")
    assert robot["source"] == "tf"
    assert robot["x"] == pytest.approx(1.0) and robot["y"] == pytest.approx(0.5)
    assert len(driver.execute_script("return consoleState.live.scan")) == 720
    path = ARTIFACTS / "map_and_robot.png"
    driver.save_screenshot(str(path))
    from PIL import Image

    image = np.asarray(Image.open(path).convert("RGB")).astype(int)
    free = np.all(image >= 250, axis=2).sum()
    walls = np.all(image <= 10, axis=2).sum()
    robot_blue = (
        (image[..., 2] > 150) & (image[..., 0] < 120) & (image[..., 1] < 170)
    ).sum()
    assert free > 10_000, "the free cells of the map are not drawn"
    assert walls > 500, "the walls of the map are not drawn"
    assert robot_blue > 20, "the robot's footprint is not drawn"


def test_a_pose_estimate_drag_publishes_initialpose(page):
    driver, robot = page
    from selenium.webdriver.common.by import By

    driver.find_element(By.CSS_SELECTOR, "button[data-mode=pose]").click()
    start = screen_of(driver, 2.0, 1.0)
    drag(driver, start, (60, -60))  # up and right on screen: yaw +45°
    expected = driver.execute_script(
        "return consoleView.toWorld(arguments[0], arguments[1])", *start
    )
    pose = latest_after(robot.initialposes, lambda m: True).pose
    planar = pose.pose.to_2d()
    scale = driver.execute_script("return consoleView.view.scale")
    assert planar.x == pytest.approx(expected[0], abs=2 / scale)
    assert planar.y == pytest.approx(expected[1], abs=2 / scale)
    assert planar.x == pytest.approx(2.0, abs=2 / scale)
    assert planar.yaw == pytest.approx(math.pi / 4, abs=0.05)
    assert pose.covariance[0] == pytest.approx(0.25)
    driver.save_screenshot(str(ARTIFACTS / "pose_estimate.png"))


def test_a_goal_drag_asks_to_navigate_there(page):
    driver, robot = page
    from selenium.webdriver.common.by import By

    driver.find_element(By.CSS_SELECTOR, "button[data-mode=goal]").click()
    start = screen_of(driver, 3.0, 1.5)
    drag(driver, start, (0, 80))  # straight down on screen: yaw -90°
    request = robot.goals.get(timeout=10)
    goal = request.goal.pose.to_2d()
    scale = driver.execute_script("return consoleView.view.scale")
    assert request.goal.frame_id == "map"
    assert goal.x == pytest.approx(3.0, abs=2 / scale)
    assert goal.y == pytest.approx(1.5, abs=2 / scale)
    assert goal.yaw == pytest.approx(-math.pi / 2, abs=0.05)
    wait_until(
        driver, "return consoleState.live.goal && consoleState.live.goal.x > 2.9"
    )
    driver.save_screenshot(str(ARTIFACTS / "goal.png"))


def test_holding_a_teleop_key_drives_and_releasing_stops(page):
    driver, robot = page
    from selenium.webdriver.common.action_chains import ActionChains

    while not robot.cmd_vels.empty():
        robot.cmd_vels.get_nowait()
    ActionChains(driver).key_down("d").perform()  # strafe right
    moving = latest_after(robot.cmd_vels, lambda m: m.twist.linear.y != 0)
    assert moving.frame_id == "base_link"
    assert moving.twist.linear.y < 0 and moving.twist.linear.x == 0
    for _ in range(3):  # repeated while held (10 Hz), not sent once
        again = latest_after(robot.cmd_vels, lambda m: True)
        assert again.twist == moving.twist, "teleop is not repeated while held"
    ActionChains(driver).key_up("d").perform()
    stopped = latest_after(robot.cmd_vels, lambda m: m.twist.linear.y == 0)
    assert stopped.twist.linear.x == 0 and stopped.twist.angular.z == 0
    time.sleep(0.5)  # deliberate: no strafing command may follow the release
    while not robot.cmd_vels.empty():
        assert robot.cmd_vels.get_nowait().twist.linear.y == 0


def test_the_on_screen_pad_drives_while_held_and_stops_on_release(page):
    driver, robot = page
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    button = driver.find_element(By.CSS_SELECTOR, "#pad button[data-teleop='0,0,1']")
    ActionChains(driver).click_and_hold(button).perform()
    turning = latest_after(robot.cmd_vels, lambda m: m.twist.angular.z != 0)
    assert turning.twist.angular.z > 0
    ActionChains(driver).release(button).perform()
    latest_after(robot.cmd_vels, lambda m: m.twist.angular.z == 0)


def test_the_wheel_zooms_and_a_drag_pans(page):
    driver, _ = page
    from selenium.webdriver.common.action_chains import ActionChains, ScrollOrigin
    from selenium.webdriver.common.by import By

    canvas = driver.find_element(By.ID, "view")
    before = driver.execute_script("return {...consoleView.view}")
    ActionChains(driver).scroll_from_origin(
        ScrollOrigin.from_element(canvas), 0, -300
    ).perform()
    zoomed = wait_until(
        driver,
        f"return consoleView.view.scale > {before['scale']} * 1.2"
        " && {...consoleView.view}",
    )
    start = (canvas.size["width"] / 2, canvas.size["height"] / 2)
    drag(driver, start, (100, 0))  # pan mode: the map follows the pointer
    after = driver.execute_script("return {...consoleView.view}")
    assert after["cx"] == pytest.approx(zoomed["cx"] - 100 / zoomed["scale"], rel=0.05)
    assert after["cy"] == pytest.approx(zoomed["cy"], abs=2 / zoomed["scale"])


def test_the_costmap_overlay_shows_when_toggled(page):
    driver, _ = page
    from PIL import Image
    from selenium.webdriver.common.by import By

    driver.find_element(By.ID, "center").click()
    driver.execute_script(
        "consoleView.view.scale = 60; consoleView.view.cx = 1;"
        "consoleView.view.cy = -0.5;"
    )
    driver.save_screenshot(str(ARTIFACTS / "costmap_off.png"))
    wait_until(driver, "return !!consoleState.layers.costmap")
    driver.find_element(By.ID, "show-costmap").click()
    painted(driver)  # the box's change asked for a redraw
    driver.save_screenshot(str(ARTIFACTS / "costmap_on.png"))
    off = np.asarray(Image.open(ARTIFACTS / "costmap_off.png").convert("RGB")).astype(
        int
    )
    on = np.asarray(Image.open(ARTIFACTS / "costmap_on.png").convert("RGB")).astype(int)

    def purple(image):
        r, g, b = image[..., 0], image[..., 1], image[..., 2]
        return ((r > 100) & (b > 100) & (g < 140)).sum()

    assert purple(on) > purple(off) + 500, "the costmap overlay is not drawn"


def test_no_console_errors_after_all_the_tools_were_used(page):
    driver, _ = page
    errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    assert errors == []
    assert driver.execute_script("return consoleState.errors") == []
    driver.save_screenshot(str(ARTIFACTS / "final.png"))
