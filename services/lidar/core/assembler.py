"""Assembles sample blocks into one evenly binned scan per revolution."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .block import SampleBlock
from .errors import ScanConfigError

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, slots=True)
class Sector:
    """An angular sector of the laser frame, counter-clockwise from start to end."""

    start_rad: float
    end_rad: float


@dataclass(frozen=True, slots=True)
class AssemblerParams:
    """How a revolution becomes a scan.

    Attributes
    ----------
    bins : evenly spaced output beams over 360°; beam k is at k · 2π / bins.
        ``None``: as many beams as the revolution has samples, so a head
        whose samples lie on a regular grid from 0° (the Delta-2A: sample i
        of a frame at start + i · 360° / (16 N)) keeps every sample at its
        own angle. A fixed count moves each sample to the nearest bin, up
        to half a bin off (±0.5° at 360): at 3 m a point 2.6 cm beside the
        wall it hit, a bias a scan matcher turns into drift.
    range_min_m, range_max_m : the model's limits; returns outside become inf.
    min_range_m : an extra floor (e.g. the robot's own wheels); 0 = off.
    crop : sectors of the laser frame masked to inf (the robot's body).
    clockwise : the device's angles grow clockwise seen from above, so the
        counter-clockwise laser-frame angle is 2π − device angle.
    max_gap_rad : a revolution with a larger angular hole is incomplete.
    publish_incomplete : emit incomplete revolutions (flagged) instead of dropping.
    """

    range_min_m: float
    range_max_m: float
    bins: int | None = None
    min_range_m: float = 0.0
    crop: tuple[Sector, ...] = ()
    clockwise: bool = True
    max_gap_rad: float = math.radians(10.0)
    publish_incomplete: bool = False


@dataclass(frozen=True, slots=True)
class Scan:
    """One revolution as a regular LaserScan in the laser frame (SI units).

    Beam k is at ``angle_min_rad + k · angle_increment_rad``; its range is the
    nearest valid return that fell within half a bin of it, ``inf`` if none.
    ``time_increment_s`` is the time from beam k to beam k + 1, negative for a
    clockwise device (beam k + 1 was measured before beam k): beam k was
    measured ``(k · time_increment_s) mod scan_time_s`` after ``stamp_ns``,
    beam 0 first.
    """

    stamp_ns: int
    angle_min_rad: float
    angle_increment_rad: float
    time_increment_s: float
    scan_time_s: float
    range_min_m: float
    range_max_m: float
    ranges_m: np.ndarray
    intensities: np.ndarray
    speed_rev_s: float
    samples: int
    complete: bool

    @property
    def angle_max_rad(self) -> float:
        return self.angle_min_rad + (self.ranges_m.shape[0] - 1) * (
            self.angle_increment_rad
        )


@dataclass(slots=True)
class AssemblerStats:
    revolutions: int = 0
    incomplete_revolutions: int = 0
    dropped_revolutions: int = 0


@dataclass(slots=True)
class _Revolution:
    stamp_ns: int
    angles: list[np.ndarray] = field(default_factory=list)
    ranges: list[np.ndarray] = field(default_factory=list)
    intensities: list[np.ndarray] = field(default_factory=list)
    speeds: list[float] = field(default_factory=list)


class Assembler:
    """Cuts a stream of sample blocks at each angle wrap into revolutions.

    A revolution starts where the device angle drops by more than π (for the
    Delta-2A: the frame whose start angle is 0.00°), or at the very first
    sample if that lies within ``max_gap_rad`` of 0. Samples before the first
    start are a partial turn and are discarded.
    """

    def __init__(self, params: AssemblerParams) -> None:
        if params.bins is not None and params.bins < 1:
            raise ScanConfigError(
                f"lidar assembler: expected bins >= 1, got {params.bins}"
            )
        if not params.range_max_m > params.range_min_m:
            raise ScanConfigError(
                "lidar assembler: expected range_max_m > range_min_m, got "
                f"{params.range_min_m}..{params.range_max_m}"
            )
        self.params = params
        self.stats = AssemblerStats()
        self._floor_m = max(params.range_min_m, params.min_range_m)
        self.reset()

    def reset(self) -> None:
        """Forget the revolution in progress (after a reconnect)."""
        self._current: _Revolution | None = None
        self._last_angle = math.nan
        self._last_start_ns: int | None = None
        self._scan_time_s = math.nan
        self._sample_period_s = 0.0

    @property
    def speed_rev_s(self) -> float:
        """Rotation speed of the last finished revolution; NaN before one."""
        return 1.0 / self._scan_time_s if self._scan_time_s > 0 else math.nan

    def push(self, block: SampleBlock) -> list[Scan]:
        """Add one block; return the scans of the revolutions it completes."""
        n = len(block)
        if n == 0:
            return []
        angles = block.angles_rad
        first = float(angles[0])
        starts = (np.flatnonzero(np.diff(angles) < -math.pi) + 1).tolist()
        fresh = math.isnan(self._last_angle) and first <= self.params.max_gap_rad
        if fresh or first - self._last_angle < -math.pi:
            starts.insert(0, 0)
        self._last_angle = float(angles[-1])
        scans: list[Scan] = []
        cut = 0
        for start in (*starts, n):
            if start > cut and self._current is not None:
                self._append(block, cut, start)
            if start == n:
                break
            stamp_ns = block.stamp_ns + int(self._offset_s(block, start) * 1e9)
            if self._current is not None:
                scan = self._finish(self._current, stamp_ns)
                if scan is not None:
                    scans.append(scan)
            self._current = _Revolution(stamp_ns=stamp_ns)
            cut = start
        return scans

    def _offset_s(self, block: SampleBlock, index: int) -> float:
        """Time from the block's first sample to sample ``index``.

        From the angle swept at the device's reported speed when it reports
        one, else from the last revolution's sample period.
        """
        if index == 0:
            return 0.0
        speed = block.speed_rev_s
        if math.isfinite(speed) and speed > 0:
            swept = (block.angles_rad[index] - block.angles_rad[0]) % TWO_PI
            return float(swept) / (TWO_PI * speed)
        return index * self._sample_period_s

    def _append(self, block: SampleBlock, begin: int, end: int) -> None:
        current = self._current
        assert current is not None
        current.angles.append(block.angles_rad[begin:end])
        current.ranges.append(block.ranges_m[begin:end])
        current.intensities.append(block.intensities[begin:end])
        if math.isfinite(block.speed_rev_s) and block.speed_rev_s > 0:
            current.speeds.append(block.speed_rev_s)

    def _finish(self, rev: _Revolution, next_start_ns: int) -> Scan | None:
        if not rev.angles:
            return None
        angles = np.concatenate(rev.angles)
        measured_s = (next_start_ns - rev.stamp_ns) * 1e-9
        if rev.speeds:
            scan_time_s = 1.0 / float(np.mean(rev.speeds))
        elif measured_s > 0:
            scan_time_s = measured_s
        else:
            scan_time_s = self._scan_time_s
        self._count_dropped(rev.stamp_ns, scan_time_s)
        self._scan_time_s = scan_time_s
        if math.isfinite(scan_time_s):
            self._sample_period_s = scan_time_s / angles.shape[0]
        complete = self._complete(angles)
        self.stats.revolutions += 1
        if not complete:
            self.stats.incomplete_revolutions += 1
            if not self.params.publish_incomplete:
                return None
        return self._scan(rev, angles, scan_time_s, complete)

    def _count_dropped(self, start_ns: int, scan_time_s: float) -> None:
        previous, self._last_start_ns = self._last_start_ns, start_ns
        if previous is None or not math.isfinite(scan_time_s) or scan_time_s <= 0:
            return
        turns = (start_ns - previous) * 1e-9 / scan_time_s
        self.stats.dropped_revolutions += max(0, round(turns) - 1)

    def _complete(self, angles: np.ndarray) -> bool:
        ordered = np.sort(angles)
        gaps = np.diff(ordered)
        wrap_gap = TWO_PI - ordered[-1] + ordered[0]
        largest = max(float(gaps.max()) if gaps.size else 0.0, wrap_gap)
        return largest <= self.params.max_gap_rad

    def _scan(
        self, rev: _Revolution, angles: np.ndarray, scan_time_s: float, complete: bool
    ) -> Scan:
        params = self.params
        bins = params.bins or angles.shape[0]
        increment = TWO_PI / bins
        ranges = np.concatenate(rev.ranges)
        intensities = np.concatenate(rev.intensities).astype(np.float32)
        laser = np.mod(TWO_PI - angles, TWO_PI) if params.clockwise else angles
        ranges = np.where(
            (ranges >= self._floor_m) & (ranges <= params.range_max_m), ranges, np.inf
        )
        for sector in params.crop:
            width = (sector.end_rad - sector.start_rad) % TWO_PI
            inside = np.mod(laser - sector.start_rad, TWO_PI) <= width
            ranges[inside] = np.inf
        index = np.floor(laser / increment + 0.5).astype(np.int64) % bins
        order = np.lexsort((ranges, index))
        ordered = index[order]
        first = np.flatnonzero(np.r_[True, ordered[1:] != ordered[:-1]])
        out_ranges = np.full(bins, np.inf, dtype=np.float32)
        out_intensities = np.zeros(bins, dtype=np.float32)
        out_ranges[ordered[first]] = ranges[order[first]]
        out_intensities[ordered[first]] = intensities[order[first]]
        finite_time = math.isfinite(scan_time_s)
        turn = -1.0 if params.clockwise else 1.0
        return Scan(
            stamp_ns=rev.stamp_ns,
            angle_min_rad=0.0,
            angle_increment_rad=increment,
            time_increment_s=turn * scan_time_s / bins if finite_time else 0.0,
            scan_time_s=scan_time_s if finite_time else 0.0,
            range_min_m=self._floor_m,
            range_max_m=params.range_max_m,
            ranges_m=out_ranges,
            intensities=out_intensities,
            speed_rev_s=1.0 / scan_time_s if finite_time else 0.0,
            samples=int(angles.shape[0]),
            complete=complete,
        )
