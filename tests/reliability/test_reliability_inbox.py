"""The runtime's input queue under a flood: bounded, fair, ticks on time,
drops counted and shown in the service's status."""

from __future__ import annotations

import queue

from mecanav.runtime import Node, Sample, Tick
from mecanav.runtime.inbox import Inbox
from schemas import Diagnostics, TwistStamped
from tests.conftest import loopback


def _sample(key: str, i: int) -> Sample:
    return Sample(key=key, message=TwistStamped(stamp_ns=i))


def test_a_full_inbox_drops_the_flooding_keys_oldest_samples_only():
    inbox = Inbox(maxlen=10)
    inbox.put(_sample("robot/odom", 0))
    inbox.put(_sample("robot/goal", 0))
    for i in range(100):
        inbox.put(_sample("robot/scan", i))
    assert len(inbox) == 10
    assert inbox.dropped_by_key == {"robot/scan": 92}
    assert inbox.dropped == 92
    events = [inbox.get(0) for _ in range(10)]
    assert [e.key for e in events[:2]] == ["robot/odom", "robot/goal"]
    # The flood keeps its newest samples, in order.
    assert [e.message.stamp_ns for e in events[2:]] == list(range(92, 100))
    assert inbox.get(0) is None


def test_a_new_key_arriving_at_a_full_inbox_of_equals_drops_the_oldest():
    inbox = Inbox(maxlen=3)
    for key in ("a", "b", "c", "d"):
        inbox.put(_sample(key, 0))
    assert inbox.dropped_by_key == {"a": 1}
    assert [inbox.get(0).key for _ in range(3)] == ["b", "c", "d"]


def test_a_tick_comes_out_before_a_backlog_of_samples():
    inbox = Inbox(maxlen=1000)
    for i in range(500):
        inbox.put(_sample("robot/scan", i))
    inbox.put(Tick(now_ns=7))
    assert inbox.get(0) == Tick(now_ns=7)
    assert inbox.get(0).message.stamp_ns == 0
    assert len(inbox) == 499


def test_the_services_status_carries_the_nodes_drop_counters(port):
    with (
        Node("watcher", loopback(listen_port=port)) as watcher,
        Node("lidar", loopback(connect_port=port), queue_size=5) as lidar,
    ):
        got: queue.Queue[Diagnostics] = queue.Queue()
        watcher.subscribe(watcher.keys.status("lidar"), got.put)
        for i in range(20):
            lidar.post(_sample("robot/cmd_vel", i))
        lidar.malformed["robot/scan"] = 3
        for _ in range(50):  # until the subscription has reached the publisher
            lidar.publish(
                lidar.keys.status("lidar"),
                Diagnostics(service="lidar", message="ok", values={"frames": 9.0}),
            )
            try:
                status = got.get(timeout=0.1)
                break
            except queue.Empty:
                continue
        else:
            raise AssertionError("no status arrived")
    assert status.values == {
        "dropped_inbox": 15.0,
        "dropped_inbox cmd_vel": 15.0,
        "dropped_malformed": 3.0,
        "dropped_malformed scan": 3.0,
        "refused": 0.0,
        "frames": 9.0,
    }
