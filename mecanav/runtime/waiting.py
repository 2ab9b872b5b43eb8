"""Scans waiting for the odometry at their own stamps, oldest first.

What tf2's message filter does in front of a laser callback: on a busy
machine the odometry can arrive after the scan it belongs to, and a scan
matched with the odometry of another instant puts the estimate off (AMCL
behind the robot, SLAM's walls a cell off). A scan waits until its odometry
has come, or until a scan ``wait_s`` newer than it has come: then its
odometry is taken as missing (measured between scans, so a node that is
itself behind the clock does not give up on odometry merely in flight).
Scans leave in the order they came, each with its own odometry or None.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterator
from typing import TypeVar

from schemas import LaserScan

from .tf import TransformError

T = TypeVar("T")


class WaitingScans:
    """A queue of scans in front of ``lookup`` (the odometry at a scan).

    ``lookup`` raising ``TransformError`` means "not yet": the scan waits
    (a caller that knows there is no odometry to wait for returns None).
    ``expired`` counts scans that waited in vain; at most ``max_scans`` wait
    (the oldest go first, counted too).
    """

    def __init__(self, wait_s: float, max_scans: int = 100) -> None:
        self.wait_ns = round(wait_s * 1e9)
        self.scans: deque[LaserScan] = deque()
        self.max_scans = max_scans
        self.expired = 0

    def add(self, scan: LaserScan) -> None:
        self.scans.append(scan)

    def ready(
        self, lookup: Callable[[LaserScan], T]
    ) -> Iterator[tuple[LaserScan, T | None]]:
        """Each scan that need not wait any more, with its odometry or None."""
        while self.scans:
            scan = self.scans[0]
            try:
                odometry = lookup(scan)
            except TransformError:
                fresh = self.scans[-1].stamp_ns - scan.stamp_ns <= self.wait_ns
                if fresh and len(self.scans) <= self.max_scans:
                    return
                self.expired += 1
                odometry = None
            self.scans.popleft()
            yield scan, odometry
