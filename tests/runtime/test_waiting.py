"""Scans waiting for their odometry: order kept, waits bounded by newer scans."""

import numpy as np

from mecanav.geometry import Transform
from mecanav.runtime.tf import TransformBuffer
from mecanav.runtime.waiting import WaitingScans
from schemas import LaserScan, TransformStamped
from schemas.geometry import Quaternion, Vector3

MS = 1_000_000


def scan(stamp_ns: int) -> LaserScan:
    return LaserScan.from_arrays(np.ones(4, np.float32), stamp_ns=stamp_ns)


def odom(tf: TransformBuffer, stamp_ns: int, x: float) -> None:
    tf.add(
        TransformStamped(
            stamp_ns=stamp_ns,
            frame_id="odom",
            child_frame_id="base_link",
            translation=Vector3(x=x),
            rotation=Quaternion(),
        )
    )


def odometry_in(tf: TransformBuffer):
    """The lookup a node gives the queue: odom -> base_link at the scan's stamp."""

    def lookup(s: LaserScan) -> Transform:
        return tf.lookup("odom", "base_link", s.stamp_ns)

    return lookup


def test_scans_wait_for_odometry_at_their_stamps_and_leave_in_order():
    tf = TransformBuffer(tolerance_s=0.0)
    odom(tf, 0, 0.0)
    waiting = WaitingScans(wait_s=0.5)
    lookup = odometry_in(tf)
    for stamp in (100 * MS, 200 * MS):
        waiting.add(scan(stamp))
    assert list(waiting.ready(lookup)) == []  # no odometry after 0 ms yet
    odom(tf, 150 * MS, 1.5)
    out = [(s.stamp_ns, t.translation[0]) for s, t in waiting.ready(lookup)]
    assert out == [(100 * MS, 1.0)]  # interpolated at its own stamp
    assert [s.stamp_ns for s in waiting.scans] == [200 * MS]


def test_a_scan_whose_odometry_never_comes_goes_on_without_it():
    tf = TransformBuffer(tolerance_s=0.0)
    odom(tf, 0, 0.0)
    waiting = WaitingScans(wait_s=0.5)
    lookup = odometry_in(tf)
    waiting.add(scan(100 * MS))
    waiting.add(scan(500 * MS))
    assert list(waiting.ready(lookup)) == []  # 0.4 s newer: still in flight
    waiting.add(scan(700 * MS))
    out = [(s.stamp_ns, t) for s, t in waiting.ready(lookup)]
    assert out == [(100 * MS, None)]  # 0.6 s newer came: given up
    assert waiting.expired == 1


def test_at_most_max_scans_wait():
    waiting = WaitingScans(wait_s=10.0, max_scans=3)

    never = odometry_in(TransformBuffer())
    for k in range(5):
        waiting.add(scan(k * MS))
    out = [s.stamp_ns for s, t in waiting.ready(never)]
    assert out == [0, 1 * MS] and waiting.expired == 2 and len(waiting.scans) == 3
