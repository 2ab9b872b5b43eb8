"""Scan de-skewing: every beam of a revolution re-expressed from one pose of the robot.

A spinning lidar measures its beams one after another: the Delta-2A's turn
takes ~140 ms, in which a robot exploring at 0.4 m/s and 1 rad/s moves 6 cm
and turns 8°, so a wall 3 m away is drawn 40 cm apart at the revolution's
seam. SLAM, AMCL and the costmaps each take a scan as seen from one pose;
:func:`deskew` moves each beam's endpoint to where the laser would have seen
it from the pose at a chosen reference time, using the odometry over the
revolution (:func:`scan_motion`), which is smooth over 140 ms where it
drifts over minutes.

Beam ``k`` of a scan was measured ``(k · time_increment) mod scan_time``
after ``stamp_ns`` (:class:`schemas.LaserScan`; a clockwise head's increment
is negative). Returns without an endpoint (non-finite ranges) keep their angle.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from mecanav.robot import Mount
from mecanav.runtime.tf import TransformBuffer, TransformError
from schemas import LaserScan
from schemas.frames import BASE_LINK, ODOM

# Odometry poses sampled across a revolution; linear in between (the motion
# over 140 ms is a smooth arc, five samples follow it to well under a mm).
KNOTS = 5


@dataclass(frozen=True, slots=True)
class ScanMotion:
    """base_link's odometry poses across a revolution.

    ``stamps_ns`` (K,) increasing; ``poses`` (K, 3) x, y (m), yaw (rad, unwrapped).
    """

    stamps_ns: np.ndarray
    poses: np.ndarray

    def at(self, stamps_ns: np.ndarray) -> np.ndarray:
        """(N, 3) poses at ``stamps_ns``, linear between the knots and carried
        on at the last (first) segment's velocity past the ends."""
        t = (stamps_ns - self.stamps_ns[0]).astype(float)
        knots = (self.stamps_ns - self.stamps_ns[0]).astype(float)
        if knots.size == 1:
            return np.repeat(self.poses[:1], t.size, axis=0)
        i = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, knots.size - 2)
        f = (t - knots[i]) / (knots[i + 1] - knots[i])
        return self.poses[i] + f[:, None] * (self.poses[i + 1] - self.poses[i])


@dataclass(frozen=True, slots=True)
class Beams:
    """A scan's beams in the laser frame: ``ranges_m`` and ``angles_rad`` (N,)."""

    ranges_m: np.ndarray
    angles_rad: np.ndarray


def mid_revolution_ns(scan: LaserScan) -> int:
    """The middle of the scan's revolution: where a moving robot was, on
    average, while it took the scan (its stamp is the revolution's start).
    Taking the pose at the stamp put AMCL's estimate half a turn (~70 ms)
    ahead of a moving robot: 2-3 cm on the simulator's missions."""
    return scan.stamp_ns + round(0.5 * scan.scan_time * 1e9)


def beam_stamps_ns(scan: LaserScan) -> np.ndarray:
    """(N,) int64 time each beam was measured."""
    offsets_s = np.arange(scan.ranges_m.size) * scan.time_increment
    if scan.scan_time > 0:
        offsets_s = np.mod(offsets_s, scan.scan_time)
    return scan.stamp_ns + np.round(offsets_s * 1e9).astype(np.int64)


def knot_stamps_ns(scan: LaserScan) -> np.ndarray:
    """``KNOTS`` instants from the scan's first beam to its last (int64, unique)."""
    end_ns = int(beam_stamps_ns(scan).max(initial=scan.stamp_ns))
    return np.unique(np.linspace(scan.stamp_ns, end_ns, KNOTS).round().astype(np.int64))


def scan_motion(
    tf: TransformBuffer, scan: LaserScan, odom_frame: str, base_frame: str
) -> ScanMotion:
    """The odometry over ``scan``'s revolution, from ``tf``.

    Knots past the newest odometry held are left out, so the motion is carried
    on at its last velocity rather than frozen at the newest pose (the scan
    often arrives before the odometry of its last beams). Raises
    :class:`~mecanav.runtime.tf.TransformError` when there is no odometry at
    the scan's start.
    """
    times = knot_stamps_ns(scan)
    newest_ns = tf.newest_stamp_ns(base_frame)
    if newest_ns is not None:
        held = times[times <= newest_ns]
        times = held if held.size >= 2 else times[:1]
    poses = np.empty((times.size, 3))
    for k, stamp_ns in enumerate(times):
        t = tf.lookup(odom_frame, base_frame, int(stamp_ns))
        poses[k] = t.translation[0], t.translation[1], t.yaw
    poses[:, 2] = np.unwrap(poses[:, 2])
    return ScanMotion(stamps_ns=times, poses=poses)


def deskew(
    scan: LaserScan, motion: ScanMotion, laser: Mount, reference_ns: int
) -> Beams:
    """``scan``'s beams as the laser would have measured them at ``reference_ns``."""
    ranges = scan.ranges_m
    angles = scan.angles_rad
    poses = motion.at(beam_stamps_ns(scan))
    ref = motion.at(np.array([reference_ns], dtype=np.int64))[0]
    hit = np.isfinite(ranges)
    # Endpoint in base_link at the beam's time, then in odom.
    lc, ls = np.cos(laser.yaw), np.sin(laser.yaw)
    lx = ranges[hit] * np.cos(angles[hit])
    ly = ranges[hit] * np.sin(angles[hit])
    bx = laser.x + lc * lx - ls * ly
    by = laser.y + ls * lx + lc * ly
    x, y, yaw = poses[hit].T
    ox = x + np.cos(yaw) * bx - np.sin(yaw) * by
    oy = y + np.sin(yaw) * bx + np.cos(yaw) * by
    # Back into base_link at the reference pose, then into the laser.
    rc, rs = np.cos(ref[2]), np.sin(ref[2])
    dx, dy = ox - ref[0], oy - ref[1]
    bx, by = rc * dx + rs * dy - laser.x, -rs * dx + rc * dy - laser.y
    lx, ly = lc * bx + ls * by, -ls * bx + lc * by
    out_ranges = ranges.astype(np.float64)
    out_angles = angles.astype(np.float64)
    out_ranges[hit] = np.hypot(lx, ly)
    # On the original angle's branch: consumers may rely on the scan's range.
    turn = np.arctan2(ly, lx) - angles[hit]
    out_angles[hit] = angles[hit] + (turn + np.pi) % (2 * np.pi) - np.pi
    return Beams(ranges_m=out_ranges, angles_rad=out_angles)


def scan_beams(scan: LaserScan) -> Beams:
    """``scan``'s beams as measured."""
    return Beams(ranges_m=scan.ranges_m, angles_rad=scan.angles_rad)


@dataclass(frozen=True, slots=True)
class ScanIntake:
    """How a service takes a scan in: its beams as seen from one instant of
    the revolution (``reference``: its ``"stamp"``, where SLAM places it, or
    its ``"middle"``, where the robot was on average while it took the scan),
    de-skewed to that instant with the odometry across the revolution when
    ``deskew`` is on. The same for the live services and the offline replays,
    so that a replay maps what the service mapped."""

    laser: Mount
    deskew: bool
    reference: Literal["stamp", "middle"]
    odom_frame: str = ODOM
    base_frame: str = BASE_LINK

    def reference_ns(self, scan: LaserScan) -> int:
        if self.reference == "middle":
            return mid_revolution_ns(scan)
        return scan.stamp_ns

    def beams(self, tf: TransformBuffer, scan: LaserScan) -> Beams:
        """The scan's beams, de-skewed to its reference instant when on (and
        as measured when there is no odometry across it: nothing to correct
        with)."""
        if not self.deskew:
            return scan_beams(scan)
        try:
            motion = scan_motion(tf, scan, self.odom_frame, self.base_frame)
        except TransformError:
            return scan_beams(scan)
        return deskew(scan, motion, self.laser, self.reference_ns(scan))
