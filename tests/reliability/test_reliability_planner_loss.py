"""The laptop side disappears mid-mission: the robot stops, the Pi side lives on.

sim + base_driver + lidar + imu_bridge + fusion as the Stack's children, the
planner as the test's own child; the test's node is the router, plays the
localizer (a fixed ``map -> odom`` measured at rest) and holds the lab's map
on the latched ``map`` key. Mid-mission the planner is SIGKILLed: the robot
must come to rest within 0.5 s of simulated time of base_driver's zero
command (its ``cmd_vel`` timeout after the last ``cmd_vel``), every Pi-side
service must stay up and keep publishing, and a new planner process must
take a goal and reach it with nothing else restarted.
"""

from __future__ import annotations

import math
import signal

import pytest

from harness.sim_config import DRIVERS, run_config
from harness.stack import Part, Stack
from mecanav.config import load_config
from tests.conftest import free_port
from tests.reliability.helpers import (
    LAB_WORLD,
    MapToOdom,
    Topics,
    at_rest,
    end,
    navigate,
    publish_lab_map,
    service,
    sleep_sim,
    speed,
    wait_for,
)

# Half real time: on a machine shared by many stacks, a starved driver
# process lags less in simulated time (the timings asserted are simulated).
SPEED = 0.5

pytestmark = [
    pytest.mark.slow,
    pytest.mark.timeout(180),
    pytest.mark.needs_firmware,
]

GOAL = (3.5, 1.0, 0.0)


def test_killing_the_planner_stops_the_robot_and_a_new_one_resumes(tmp_path):
    config_path = run_config(
        tmp_path, free_port(), world=_world(tmp_path), speed=SPEED, seed=1
    )
    cmd_vel_timeout_s = load_config(config_path).base_driver.cmd_vel_timeout_s
    parts = [Part(s) for s in ("sim", *DRIVERS, "fusion")]
    with Stack(
        parts, log_dir=tmp_path, config=config_path, sim_time=True, own_router=True
    ) as stack:
        node = stack.node
        rec = Topics(
            node,
            truth=node.keys.sim_truth,
            odom=node.keys.odom,
            wheel=node.keys.odom_wheel,
            scan=node.keys.scan,
            state=node.keys.base_state,
            cmd=node.keys.cmd_vel,
            result=node.keys.nav_result,
        )
        publish_lab_map(node)
        wait_for(
            "fused odometry and the base connected",
            lambda: (
                rec.latest("odom")
                and (s := rec.latest("state")) is not None
                and s.link == "connected"
            ),
            stack,
        )
        sleep_sim(node, 0.5)
        localizer = MapToOdom.from_rest(node, rec.latest("truth"), rec.latest("odom"))
        localizer.start()
        planner = service(stack, "planner", tmp_path)
        replanner = None
        try:
            navigate(node, stack, GOAL)
            wait_for(
                "the robot drives",
                lambda: (t := rec.latest("truth")) and speed(t) > 0.1,
                stack,
            )
            sleep_sim(node, 1.0)
            planner.send_signal(signal.SIGKILL)
            planner.wait(timeout=10)
            killed_ns = node.clock.now_ns()
            sleep_sim(node, 2.0)
            stack.check()  # every Pi-side service is still running
            # Message stamps: the senders' simulated time, not the test's
            # reading when the message arrived.
            last_cmd_ns = max(c.stamp_ns for _, c in rec.all("cmd"))
            zero_ns = next(
                s.stamp_ns
                for _, s in rec.all("state")
                if s.stamp_ns > last_cmd_ns and s.targets_mps == (0.0, 0.0, 0.0, 0.0)
            )
            # At rest: below 3 % of the top speed (the PID's integral holds a
            # PWM inside the motors' deadband, leaving a mm/s creep for a while).
            moving = [
                m.stamp_ns
                for _, m in rec.all("truth")
                if m.stamp_ns > last_cmd_ns and not at_rest(m)
            ]
            rest_ns = max(moving) if moving else last_cmd_ns
            zero_s = (zero_ns - last_cmd_ns) / 1e9
            rest_s = (rest_ns - last_cmd_ns) / 1e9
            print(
                f"\nplanner killed: last cmd_vel -> zero wheel targets {zero_s:.3f} s,"
                f" -> robot at rest {rest_s:.3f} s (sim time; cmd_vel timeout "
                f"{cmd_vel_timeout_s} s)"
            )
            assert rest_s <= 0.5, rest_s
            # The Pi side went on publishing after the planner died.
            for name in ("wheel", "odom", "scan", "state"):
                stamps = [m.stamp_ns for _, m in rec.all(name)]
                assert any(t > killed_ns + 1.5e9 for t in stamps), name
            assert all(s.link == "connected" for _, s in rec.all("state")[-20:])

            replanner = service(stack, "planner", tmp_path, suffix="-2")
            goal_id = navigate(node, stack, GOAL)
            result = wait_for(
                "the new planner reaches the goal",
                lambda: next(
                    (r for _, r in rec.all("result") if r.goal_id == goal_id), None
                ),
                stack,
                timeout_s=90,
            )
            end_pose = rec.latest("truth").pose.pose.to_2d()
            assert result.state == "succeeded", result
            error_m = math.hypot(end_pose.x - GOAL[0], end_pose.y - GOAL[1])
            assert error_m < 0.15, (end_pose, error_m)  # fused odometry drift
            assert replanner.poll() is None
            stack.check()
        finally:
            localizer.close()
            end(planner)
            if replanner is not None:
                end(replanner)


def _world(run_dir) -> str:
    path = run_dir / "world.toml"
    path.write_text(LAB_WORLD)
    return str(path)
