"""The AMCL node over real Zenoh on loopback: map, tf odometry, scans in; pose out."""

from __future__ import annotations

import queue
import threading
import time

import numpy as np
import pytest

from harness.amcl import scenario as sc
from mecanav.config import MecanavConfig
from mecanav.geometry import Transform
from mecanav.runtime import Node, ServiceError
from mecanav.se2 import Pose2
from schemas import (
    GlobalLocalizationRequest,
    LaserScan,
    OccupancyGrid,
    Pose,
    Pose2D,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
    SetPoseRequest,
)
from services.amcl import node as amcl_node
from tests.conftest import loopback, wait_matched

SCAN_PERIOD_NS = 142_857_143  # 7 Hz


def lab_grid() -> OccupancyGrid:
    lab = sc.lab_map()
    return OccupancyGrid.from_array(
        lab.occupancy,
        resolution_m=lab.resolution_m,
        origin=Pose2D(x=lab.origin.x, y=lab.origin.y, yaw=lab.origin.yaw),
        frame_id="map",
    )


@pytest.fixture
def amcl_running(port):
    """An AMCL node and a test node that plays the robot; yields the latter."""
    config = MecanavConfig()
    with (
        Node("sim", loopback(listen_port=port)) as robot,
        Node("amcl", loopback(connect_port=port)) as amcl,
    ):
        thread = threading.Thread(
            target=amcl_node.run, args=(config, amcl), daemon=True
        )
        thread.start()
        keys = robot.keys
        wait_matched(robot.session, [keys.map.expr, keys.scan.expr], "amcl")
        yield robot
        amcl.stop()
        thread.join(timeout=5)


def test_node_without_a_map_refuses_global_localization(amcl_running):
    robot = amcl_running
    with pytest.raises(ServiceError) as err:
        robot.call(robot.keys.global_localization, GlobalLocalizationRequest())
    assert err.value.code == "NoMap"


def test_node_finds_the_robot_on_its_own_and_publishes_pose_and_tf(amcl_running):
    robot = amcl_running
    keys = robot.keys
    poses: queue.Queue = queue.Queue()
    transforms: queue.Queue = queue.Queue()
    statuses: queue.Queue = queue.Queue()
    states: queue.Queue = queue.Queue()
    robot.subscribe(keys.amcl_pose, poses.put)
    robot.subscribe(keys.tf("map", "odom"), transforms.put)
    robot.subscribe(keys.status("amcl"), statuses.put)
    robot.subscribe(keys.localization, states.put)
    robot.publish(keys.map, lab_grid())
    robot.wait(0.5)

    mount = MecanavConfig().robot.laser
    grid = sc.lab_map().grid()
    truth = sc.drive(sc.LAB_LOOP, 4.0)
    tour = sc.simulate(
        grid,
        truth,
        Pose2(x=mount.x, y=mount.y, yaw=mount.yaw),
        np.random.default_rng(0),
    )
    stamps = 1_000_000_000 + SCAN_PERIOD_NS * np.arange(len(truth) + 1)

    def odom(i: int) -> None:
        o = tour.odom[min(i, len(truth) - 1)]
        robot.publish_transform(
            "odom", "base_link", Transform.planar(*o), stamp_ns=int(stamps[i])
        )

    odom(0)
    for i in range(len(truth)):
        odom(i + 1)  # odometry runs ahead of the scans, as on the robot
        robot.publish(
            keys.scan,
            LaserScan.from_arrays(
                tour.ranges_m[i],
                stamp_ns=int(stamps[i]),
                frame_id="laser",
                angle_min=0.0,
                angle_increment=float(tour.angles_rad[1]),
                range_min=tour.range_min_m,
                range_max=tour.range_max_m,
            ),
        )
        robot.wait(0.03)

    by_stamp = {int(s): i for i, s in enumerate(stamps[:-1])}
    last = None
    while True:
        try:
            last = poses.get(timeout=5.0)
        except queue.Empty:
            break
        if last.stamp_ns == stamps[len(truth) - 1]:
            break
    assert last is not None
    i = by_stamp[last.stamp_ns]
    p = last.pose.pose.to_2d()
    assert np.hypot(p.x - truth[i, 0], p.y - truth[i, 1]) < 0.1
    assert last.frame_id == "map"
    cov = last.pose.covariance_matrix
    assert 0 < cov[0, 0] < 0.05 and 0 < cov[5, 5] < 0.05

    status = None
    while not statuses.empty():
        status = statuses.get_nowait()
    assert status is not None and status.values["converged"] == 1.0
    assert status.message.startswith("converged")  # (behind: stamps from 1 s)

    seen = []
    while not states.empty():
        seen.append(states.get_nowait())
    assert len(seen) >= len(truth) - 5  # one with every scan
    assert seen[0].state != "converged"  # a global search starts unsure
    last_state = seen[-1]
    assert last_state.source == "amcl" and last_state.state == "converged"
    (only,) = last_state.hypotheses
    assert np.hypot(only.pose.x - truth[-1, 0], only.pose.y - truth[-1, 1]) < 0.1
    assert only.weight > 0.9 and last_state.fit > 0.9

    tf = None
    while not transforms.empty():
        tf = transforms.get_nowait()
    assert tf is not None and tf.child_frame_id == "odom"
    # Post-dated by transform_tolerance (1.25 s), as amcl.
    assert (tf.stamp_ns - stamps[len(truth) - 1]) == 1_250_000_000

    reply = robot.call(keys.global_localization, GlobalLocalizationRequest())
    assert reply.particles == MecanavConfig().amcl.filter.global_particles


def test_node_refuses_a_pose_in_another_frame_or_off_the_map_and_accepts_one_in_map(
    amcl_running,
):
    robot = amcl_running
    robot.publish(robot.keys.map, lab_grid())
    robot.wait(0.5)
    pose = PoseWithCovariance(pose=Pose.planar(1.0, 1.0, 0.0))
    with pytest.raises(ServiceError) as err:
        robot.call(
            robot.keys.set_pose,
            SetPoseRequest(pose=PoseWithCovarianceStamped(frame_id="odom", pose=pose)),
        )
    assert err.value.code == "BadFrame"
    far = PoseWithCovariance(pose=Pose.planar(1e6, 1e6, 0.0))
    with pytest.raises(ServiceError, match="expected a place on the map") as err:
        robot.call(
            robot.keys.set_pose,
            SetPoseRequest(pose=PoseWithCovarianceStamped(frame_id="map", pose=far)),
        )
    assert err.value.code == "BadPose"
    ok = robot.call(
        robot.keys.set_pose,
        SetPoseRequest(pose=PoseWithCovarianceStamped(frame_id="map", pose=pose)),
    )
    assert ok.ok


def test_a_scan_that_comes_before_its_odometry_waits_for_it(amcl_running):
    """On a busy machine the odometry at a scan's stamp can come after the
    scan (tf2's message filter case): the scan waits instead of being
    skipped, and the filter's first update answers for it."""
    robot = amcl_running
    keys = robot.keys
    poses: queue.Queue = queue.Queue()
    robot.subscribe(keys.amcl_pose, poses.put)
    robot.publish(keys.map, lab_grid())
    robot.wait(0.5)
    stamp = time.time_ns()
    robot.publish(
        keys.scan,
        LaserScan.from_arrays(
            np.full(360, 2.0, np.float32),
            stamp_ns=stamp,
            frame_id="laser",
            angle_min=0.0,
            angle_increment=2 * np.pi / 360,
            range_min=0.1,
            range_max=8.0,
        ),
    )
    robot.wait(0.3)
    assert poses.empty()  # no odometry yet: nothing to say
    for dt_ns in (-20_000_000, 20_000_000):
        robot.publish_transform(
            "odom", "base_link", Transform.planar(1.0, 1.0, 0.0), stamp_ns=stamp + dt_ns
        )
    assert poses.get(timeout=5.0).stamp_ns == stamp
