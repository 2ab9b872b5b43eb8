"""Pub/sub, latching, queries and liveliness between two real processes on loopback."""

from __future__ import annotations

import queue
import threading
import time

import numpy as np
import pytest

from mecanav.runtime import Node, ServiceTimeout, ServiceUnavailable
from schemas import SaveMapRequest
from tests.conftest import free_port, loopback, wait_matched

pytestmark = pytest.mark.slow


def wait_ready(child, timeout_s: float = 15.0) -> None:
    """Block until the child prints ``ready`` (or fail with its stderr)."""
    lines: queue.Queue[str] = queue.Queue()
    threading.Thread(
        target=lambda: lines.put(child.stdout.readline()), daemon=True
    ).start()
    try:
        line = lines.get(timeout=timeout_s)
    except queue.Empty:
        child.kill()
        pytest.fail(f"peer not ready in {timeout_s} s: {child.stderr.read()}")
    assert line.strip() == "ready", child.stderr.read()


def peer(spawn, role: str, port: int, arg: str | None = None):
    child = spawn("tests/integration/peer.py", role, str(port), *([arg] if arg else []))
    wait_ready(child)
    return child


def received(got: queue.Queue, n: int, child, timeout_s: float = 10.0) -> list:
    """``n`` messages of ``got``, each within ``timeout_s``; fails saying how
    many came (and what the peer said)."""
    items = []
    for _ in range(n):
        try:
            items.append(got.get(timeout=timeout_s))
        except queue.Empty:
            child.kill()
            pytest.fail(
                f"{len(items)} of {n} messages, none more within {timeout_s} s; "
                f"peer: {child.stderr.read()}"
            )
    return items


def served(node: Node) -> None:
    """Until ``node`` knows of the peer's save_map queryable."""
    wait_matched(
        node.session, node.keys.save_map.expr, "the peer's save_map", queryables=True
    )


def test_scans_published_in_another_process_arrive_in_order(spawn, port):
    child = peer(spawn, "scans", port, "50")
    got: queue.Queue = queue.Queue()
    with Node("test", loopback(connect_port=port)) as node:
        node.subscribe(node.keys.scan, got.put)
        stamps = [m.stamp_ns for m in received(got, 50, child)]
    assert stamps == list(range(50))


def test_a_latched_map_reaches_a_subscriber_that_joins_later(spawn, port):
    # The map was published before the peer said ready, to nobody: only the
    # latch can bring it to us.
    peer(spawn, "latched", port)
    got: queue.Queue = queue.Queue()
    with Node("late", loopback(connect_port=port)) as node:
        node.subscribe(node.keys.map, got.put)
        grid = got.get(timeout=10)
    np.testing.assert_array_equal(grid.cells_array, np.eye(4) * 100)


def test_a_query_gets_its_reply(spawn, port):
    peer(spawn, "server", port, "0")
    with Node("client", loopback(connect_port=port)) as node:
        served(node)
        response = node.call(
            node.keys.save_map, SaveMapRequest(path="lab"), timeout_s=5
        )
    assert response.ok and response.yaml_path == "lab.yaml"


def test_a_slow_service_times_out_with_a_clear_error(spawn, port):
    peer(spawn, "server", port, "3")
    with Node("client", loopback(connect_port=port)) as node:
        served(node)
        started = time.monotonic()
        with pytest.raises(ServiceTimeout, match="did not answer within 0.5 s"):
            node.call(node.keys.save_map, SaveMapRequest(), timeout_s=0.5)
        assert time.monotonic() - started < 2.0


def test_a_call_nobody_serves_is_unavailable_at_once():
    with Node("lonely", loopback(listen_port=free_port())) as node:
        with pytest.raises(ServiceUnavailable, match="is that service running"):
            node.call(node.keys.save_map, SaveMapRequest(), timeout_s=2.0)


def test_liveliness_appears_and_disappears_when_the_process_is_killed(spawn, port):
    child = peer(spawn, "alive", port)
    events: queue.Queue = queue.Queue()
    with Node("watcher", loopback(connect_port=port)) as node:
        node.session.liveliness().declare_subscriber(
            node.keys.alive("peer_alive"),
            lambda s: events.put((str(s.kind), str(s.key_expr))),
            history=True,
        )
        assert events.get(timeout=10) == ("SampleKind.PUT", "robot/alive/peer_alive")
        assert "robot/alive/peer_alive" in node.alive()
        child.kill()
        kind, key = events.get(timeout=20)
        assert (kind, key) == ("SampleKind.DELETE", "robot/alive/peer_alive")


def test_malformed_payloads_are_dropped_while_good_ones_still_flow(spawn, port):
    child = peer(spawn, "garbage", port, "20")
    got: queue.Queue = queue.Queue()
    with Node("test", loopback(connect_port=port)) as node:
        node.subscribe(node.keys.scan, got.put)
        stamps = [m.stamp_ns for m in received(got, 20, child)]
        assert sum(node.malformed.values()) == 40
    assert stamps == list(range(20))
