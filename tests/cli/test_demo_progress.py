"""The demo's exploration phase says how it goes while ``mecanav explore``
runs (a pass takes minutes): a fake stack whose pass blocks, a fast period."""

from __future__ import annotations

import threading
import time
from types import SimpleNamespace

import numpy as np

from harness.demo import phases
from mecanav.config import MecanavConfig
from schemas import Diagnostics, Keys, OccupancyGrid


class _WallClock:
    def now_ns(self) -> int:
        return time.monotonic_ns()

    def sleep_until(self, stamp_ns: int, stop: threading.Event) -> None:
        stop.wait(max(0.0, (stamp_ns - self.now_ns()) / 1e9))


class _Node:
    """What the phase reads: a map with 1 m² free, the explore status."""

    def __init__(self) -> None:
        self.keys = Keys("robot")
        self.clock = _WallClock()
        grid = OccupancyGrid.from_array(np.zeros((10, 10), np.int8), resolution_m=0.1)
        self.map = SimpleNamespace(value=grid)
        self.status = SimpleNamespace(value=None)

    def latest(self, topic):
        return self.map if topic.expr == self.keys.map.expr else self.status

    def publish(self, topic, message) -> None:
        pass


class _Stack:
    """A stack whose one pass of ``mecanav explore`` blocks for ``pass_s``."""

    def __init__(self, pass_s: float) -> None:
        self.node = _Node()
        self.pass_s = pass_s

    def check(self) -> None:
        pass

    def run_to_end(self, name: str, command: list[str], log_name: str) -> int:
        time.sleep(self.pass_s)
        self.node.status.value = Diagnostics(
            service="explore", values={"frontiers_reached": 0, "abandoned": 0}
        )
        return 0

    def log(self, name: str) -> str:
        return ""


def test_exploration_reports_progress_while_a_pass_runs(monkeypatch):
    assert phases.PROGRESS_PERIOD_S <= 15.0
    monkeypatch.setattr(phases, "PROGRESS_PERIOD_S", 0.05)
    lines: list[str] = []
    phases.explore(MecanavConfig(), _Stack(pass_s=0.5), 60.0, 0.5, 1, lines.append)
    beats = [line for line in lines if line.startswith("  exploring:")]
    assert len(beats) >= 4, lines
    assert "of 60 s (sim), 1 m² mapped free" in beats[0]
    assert lines[-1] == "  exploration pass 1: 0 frontiers reached, 0 abandoned"
    count = len(lines)
    time.sleep(0.2)
    assert len(lines) == count, "the heartbeat went on after the phase"
