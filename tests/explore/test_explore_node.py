"""The explorer over real Zenoh: frontier goal out, next goal after success, done."""

from __future__ import annotations

import math
import queue
import threading

import msgspec
import numpy as np
import pytest

from mecanav.config import MecanavConfig
from mecanav.runtime import Call, Node
from schemas import (
    NavigateToPoseRequest,
    NavigateToPoseResponse,
    NavStatus,
    OccupancyGrid,
    Pose,
    Pose2D,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
)
from services.explore import node as explore_node
from tests.conftest import loopback

RES = 0.1


def room_with_door(open_door: bool) -> OccupancyGrid:
    cells = np.zeros((40, 60), np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = 100
    if open_door:
        cells[15:25, -1] = 0
        cells = np.pad(cells, ((0, 0), (0, 20)), constant_values=-1)
    return OccupancyGrid.from_array(
        cells, resolution_m=RES, origin=Pose2D(), frame_id="map"
    )


def test_explorer_drives_to_the_door_then_stops_when_the_map_is_closed(port):
    config = MecanavConfig()
    config = msgspec.structs.replace(
        config,
        explore=msgspec.structs.replace(config.explore, replan_period_s=0.1),
    )
    with (
        Node("planner", loopback(listen_port=port)) as planner,
        Node("explore", loopback(connect_port=port)) as explorer,
    ):
        requests: queue.Queue = queue.Queue()
        calls = planner.inputs(planner.keys.navigate)

        def serve():
            for event in calls:
                if isinstance(event, Call):
                    requests.put(event.request)
                    event.reply(NavigateToPoseResponse(goal_id=f"g{requests.qsize()}"))

        threading.Thread(target=serve, daemon=True).start()
        done = threading.Event()

        def explore():
            explore_node.run(config, explorer)
            done.set()

        threading.Thread(target=explore, daemon=True).start()
        planner.wait(0.5)
        planner.publish(planner.keys.map, room_with_door(open_door=True))
        planner.publish(
            planner.keys.slam_pose,
            PoseWithCovarianceStamped(
                frame_id="map", pose=PoseWithCovariance(pose=Pose.planar(3.0, 2.0, 0.0))
            ),
        )
        request: NavigateToPoseRequest = requests.get(timeout=10)
        goal = request.goal.pose.to_2d()
        # The default 0.25 m clearance keeps the goal two cells inside the door.
        assert goal.x == pytest.approx(5.75, abs=0.01)
        assert goal.y == pytest.approx(2.0, abs=0.15)
        # The planner gets there; the map now shows a closed room.
        planner.publish(planner.keys.map, room_with_door(open_door=False))
        planner.wait(0.3)
        planner.publish(
            planner.keys.nav_status, NavStatus(goal_id="g1", state="succeeded")
        )
        assert done.wait(10), "the explorer did not notice that the map is complete"
        assert requests.empty()


def test_a_frontier_still_there_after_it_was_reached_is_not_chosen_again(port):
    """A frontier the lidar cannot clear from its goal would loop for ever: each
    goal keeps away from those reached, and exploration ends."""
    config = MecanavConfig()
    config = msgspec.structs.replace(
        config,
        explore=msgspec.structs.replace(config.explore, replan_period_s=0.1),
    )
    with (
        Node("planner", loopback(listen_port=port)) as planner,
        Node("explore", loopback(connect_port=port)) as explorer,
    ):
        goals: list = []
        calls = planner.inputs(planner.keys.navigate)

        def serve():
            # Every goal is reached at once; the map never changes.
            for event in calls:
                if isinstance(event, Call):
                    goals.append(event.request.goal.pose.to_2d())
                    goal_id = f"g{len(goals)}"
                    event.reply(NavigateToPoseResponse(goal_id=goal_id))
                    planner.wait(0.3)
                    planner.publish(
                        planner.keys.nav_status,
                        NavStatus(goal_id=goal_id, state="succeeded"),
                    )

        threading.Thread(target=serve, daemon=True).start()
        done = threading.Event()

        def explore():
            explore_node.run(config, explorer)
            done.set()

        threading.Thread(target=explore, daemon=True).start()
        planner.wait(0.5)
        planner.publish(planner.keys.map, room_with_door(open_door=True))
        planner.publish(
            planner.keys.slam_pose,
            PoseWithCovarianceStamped(
                frame_id="map", pose=PoseWithCovariance(pose=Pose.planar(3.0, 2.0, 0.0))
            ),
        )
        assert done.wait(20), f"the explorer kept going: {len(goals)} goals"
    assert 1 <= len(goals) <= 4
    for i, a in enumerate(goals):
        for b in goals[i + 1 :]:
            assert math.hypot(a.x - b.x, a.y - b.y) > 0.5
