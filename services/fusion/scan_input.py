"""The fusion node's scan-odometry input: scans in, pose measurements out.

Matching takes milliseconds, so it runs on a worker thread beside the
filter's loop: :meth:`ScanInput.offer` hands it a scan with a snapshot of
the filter's state (a full queue drops the scan and counts it; so does a set
pose, for the scans still queued with the old estimate). The worker
de-skews the scan to the middle of its revolution with the filter's twist
(:func:`to_sweep`, :mod:`mecanav.deskew`), matches it
(:class:`~.core.scan_odometry.ScanOdometry`, a new chain anchored at the
filter's pose at the sweep's time) and posts the pose into the node's input
loop as the filter's measurement of input ``laser``, fused at its own stamp
(rewinding and replaying the filter, as it arrives a revolution late); a
copy goes out on ``odom/laser``.
"""

from __future__ import annotations

import logging
import queue
import threading
import time

import numpy as np

from mecanav.deskew import (
    ScanMotion,
    deskew,
    knot_stamps_ns,
    mid_revolution_ns,
    scan_beams,
)
from mecanav.robot import Mount
from mecanav.runtime import Node
from mecanav.se2 import compose
from schemas import LaserScan, Pose, PoseWithCovariance, PoseWithCovarianceStamped

from .config import ScanOdometryConfig
from .core import FilterState
from .core.ekf import SCAN_SENSOR
from .core.measurements import PoseMeasurement
from .core.scan_odometry import BodyTwist, MatchStatus, ScanMatch, ScanOdometry, Sweep
from .core.scan_odometry import motion as twist_motion

log = logging.getLogger(__name__)

# Variance of the pose members a planar matcher does not measure (z, roll, pitch).
UNMEASURED_VARIANCE = 1e6


def prior_of(state: FilterState) -> BodyTwist:
    """The filter's body twist (zero before it has started)."""
    if not state.initialized:
        return BodyTwist()
    v, w = state.linear_velocity, state.angular_velocity
    return BodyTwist(vx_m_s=float(v[0]), vy_m_s=float(v[1]), vyaw_rad_s=float(w[2]))


def planar_pose(state: FilterState) -> np.ndarray:
    """The filter's (x, y, yaw)."""
    p = state.position
    return np.array([p[0], p[1], state.orientation_rpy[2]])


def constant_motion(scan: LaserScan, twist: BodyTwist, reference_ns: int) -> ScanMotion:
    """The base over ``scan``'s revolution at a constant ``twist``, in the
    frame of its pose at ``reference_ns``."""
    stamps = knot_stamps_ns(scan)
    poses = np.array(
        [twist_motion(twist, (int(t) - reference_ns) * 1e-9) for t in stamps]
    )
    return ScanMotion(stamps_ns=stamps, poses=poses)


def to_sweep(
    scan: LaserScan, twist: BodyTwist, laser: Mount, cfg: ScanOdometryConfig
) -> Sweep:
    """The scan's returns in ``base_link`` at the middle of its revolution.

    De-skewed with ``twist`` when ``cfg.deskew`` is on; returns outside
    ``min_range_m`` … ``max_range_m`` (and non-finite ones) are left out.
    """
    reference_ns = mid_revolution_ns(scan)
    beams = (
        deskew(scan, constant_motion(scan, twist, reference_ns), laser, reference_ns)
        if cfg.deskew
        else scan_beams(scan)
    )
    ranges = np.asarray(beams.ranges_m, dtype=float)
    angles = np.asarray(beams.angles_rad, dtype=float)
    with np.errstate(invalid="ignore"):
        keep = (
            np.isfinite(ranges)
            & np.isfinite(angles)
            & (ranges >= cfg.min_range_m)
            & (ranges <= cfg.max_range_m)
        )
    r, a = ranges[keep], angles[keep] + laser.yaw
    points = np.column_stack([laser.x + r * np.cos(a), laser.y + r * np.sin(a)])
    return Sweep(
        stamp_ns=reference_ns, points=points, period_s=max(scan.scan_time, 0.0)
    )


# The pose members a planar match measures: x, y and yaw.
MEASURED = [0, 1, 5]


def to_measurement(match: ScanMatch) -> PoseMeasurement:
    """A match as the filter's pose measurement of input ``laser``: (x, y,
    yaw) and their 3 × 3 covariance, the other members unmeasured."""
    pose = np.zeros(6)
    pose[MEASURED] = match.pose
    covariance = np.diag(np.full(6, UNMEASURED_VARIANCE))
    covariance[np.ix_(MEASURED, MEASURED)] = match.covariance
    return PoseMeasurement(
        sensor=SCAN_SENSOR,
        stamp_ns=match.stamp_ns,
        pose=pose,
        pose_covariance=covariance,
    )


def to_pose_message(
    measured: PoseMeasurement, frame_id: str
) -> PoseWithCovarianceStamped:
    """The measurement as PoseWithCovarianceStamped, for ``odom/laser``."""
    x, y, yaw = (float(measured.pose[k]) for k in MEASURED)
    return PoseWithCovarianceStamped(
        stamp_ns=measured.stamp_ns,
        frame_id=frame_id,
        pose=PoseWithCovariance(
            pose=Pose.planar(x, y, yaw),
            covariance=tuple(measured.pose_covariance.ravel().tolist()),
        ),
    )


class ScanInput:
    """Matches scans on a worker thread and posts the poses to the node."""

    def __init__(
        self, cfg: ScanOdometryConfig, laser: Mount, world_frame: str, node: Node
    ) -> None:
        self._cfg = cfg
        self._laser = laser
        self._frame = world_frame
        self._node = node
        self._matcher = ScanOdometry(cfg.matcher)
        self._queue: queue.Queue[tuple[LaserScan, FilterState, int]] = queue.Queue(
            maxsize=cfg.queue_size
        )
        # Bumped by restart() on the node's loop; the worker's chain belongs
        # to the generation it last matched in.
        self._generation = 0
        self._chain_generation = 0
        self.received = 0
        self.before_filter = 0
        self.dropped = 0
        self.stale = 0
        self.matched = 0
        self.degenerate = 0
        self.new_keyframes = 0
        self.outcomes: dict[MatchStatus, int] = {
            status: 0 for status in MatchStatus if status is not MatchStatus.MATCHED
        }
        self.match_s_total = 0.0
        self._thread = threading.Thread(target=self._work, daemon=True)
        self._thread.start()

    def offer(self, scan: LaserScan, state: FilterState) -> None:
        """Queue ``scan`` with the filter's state, or drop it if full."""
        self.received += 1
        if not state.initialized:
            self.before_filter += 1  # nothing to anchor a chain to yet
            return
        try:
            self._queue.put_nowait((scan, state, self._generation))
        except queue.Full:
            self.dropped += 1

    def restart(self) -> None:
        """End the chain (the filter's pose was set): the next scan starts one.

        Scans still queued came with the old estimate, which would anchor
        the new chain where the robot no longer is: they are dropped.
        """
        self._generation += 1

    def _work(self) -> None:
        topic = self._node.keys.odom_laser
        while not self._node.stopping:
            try:
                scan, state, generation = self._queue.get(timeout=0.25)
            except queue.Empty:
                continue
            if generation != self._generation:
                self.stale += 1  # offered before the filter's pose was set
                continue
            if generation != self._chain_generation:
                self._chain_generation = generation
                self._matcher.reset()
            started = time.process_time()
            match = self._match(scan, state)
            self.match_s_total += time.process_time() - started
            self.new_keyframes += match.new_keyframe
            if not match.ok:
                self.outcomes[match.status] += 1
                if match.status is not MatchStatus.CHAIN_START:
                    log.debug("scan at %d: %s", scan.stamp_ns, match.status.value)
                continue
            self.matched += 1
            self.degenerate += match.degenerate
            # The filter takes the pose in-process, on the node's loop;
            # odom/laser is a copy for others to see.
            measured = to_measurement(match)
            self._node.publish(topic, to_pose_message(measured, self._frame))
            self._node.post(measured)

    def _match(self, scan: LaserScan, state: FilterState) -> ScanMatch:
        prior = prior_of(state)
        here, then_ns = planar_pose(state), state.stamp_ns

        def anchor(stamp_ns: int) -> np.ndarray:
            return compose(here, twist_motion(prior, (stamp_ns - then_ns) * 1e-9))

        sweep = to_sweep(scan, prior, self._laser, self._cfg)
        return self._matcher.match(sweep, prior, anchor)

    def diagnostics(self) -> dict[str, float]:
        """Counters for ``status/fusion``, under ``scan.``."""
        processed = self.matched + sum(self.outcomes.values())
        values = {
            "scan.received": float(self.received),
            "scan.before_filter": float(self.before_filter),
            "scan.dropped": float(self.dropped),
            "scan.stale": float(self.stale),
            "scan.matched": float(self.matched),
            "scan.degenerate": float(self.degenerate),
            "scan.new_keyframes": float(self.new_keyframes),
            "scan.match_ms_mean": (
                1e3 * self.match_s_total / processed if processed else 0.0
            ),
        }
        for status, count in self.outcomes.items():
            values[f"scan.{status.name.lower()}"] = float(count)
        return values
