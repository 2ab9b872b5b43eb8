"""``mecanav slam replay``: map a recorded log offline, as the live node would.

One intake (:func:`feed`) for every log format: scans in stamp order, each
with the odometry looked up where the SLAM says its clock is
(``Slam.odometry_offset_ns``: the fitted delay of the odometry against the
scans). :func:`finish` writes what a replay produced: ``trajectory.tum`` (the
base), ``trajectory_laser.tum`` (the laser: ground truth is often in the
sensor's frame), ``map.yaml`` + ``map.pgm`` (ROS map_server) and ``map.png``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from typing import Protocol

import numpy as np

from mecanav.benchmark import Progress
from mecanav.mapfile import GridMap, MapOrigin, save_map, write_atomic
from mecanav.se2 import Pose2, compose
from services.slam.config import SlamConfig
from services.slam.core import MapGrid, Slam, SlamStats, Trajectory
from services.slam.datasets import read_carmen

# A log's scanner may see 80 m; beyond this the beams of a 1° scanner are
# over 0.35 m apart and their angle error is worth more than a cell, so a
# replay that reads its range limits from the log maps no further.
MAPPING_RANGE_M = 20.0


def sick_config() -> SlamConfig:
    """The defaults for a log that says nothing of its scanner but that it
    is a SICK LMS of the CARMEN era (0.1-80 m): mapped 0.1-20 m."""
    return SlamConfig(laser_min_dist=0.1, laser_max_dist=MAPPING_RANGE_M)


@dataclass(frozen=True, slots=True)
class Scan:
    """One scan of a log: stamp, ranges (``inf`` = no return) and beam angles."""

    stamp_ns: int
    ranges_m: np.ndarray
    angles_rad: np.ndarray


@dataclass(frozen=True, slots=True)
class ReplayResult:
    """What a replay produced: every scan's pose, the map, and how long it took."""

    trajectory: Trajectory
    grid: MapGrid
    stats: SlamStats
    wall_s: float
    log_duration_s: float
    odometry_delay_s: float | None
    scan_ms: np.ndarray

    @property
    def realtime_factor(self) -> float:
        return self.log_duration_s / self.wall_s


class OdometryTrack(Protocol):
    """Odometry to look up at any stamp: a log's series, a recording's tf."""

    def at(self, stamp_ns: int) -> Pose2 | None: ...


def feed(
    slam: Slam,
    scans: Iterable[Scan],
    odometry: OdometryTrack,
    progress: Progress | None = None,
    name: str = "log",
) -> tuple[float, np.ndarray]:
    """Map every scan whose stamp increases, each with the odometry at its
    stamp plus the SLAM's fitted offset (none outside the odometry's span);
    returns the log's duration mapped, s, and the time each scan took, ms."""
    first_ns = last_ns = None
    skipped = 0
    scan_ms: list[float] = []
    for scan in scans:
        if last_ns is not None and scan.stamp_ns <= last_ns:
            skipped += 1
            continue
        odom = odometry.at(scan.stamp_ns + slam.odometry_offset_ns)
        t0 = time.perf_counter()
        slam.add_scan(scan.stamp_ns, scan.ranges_m, scan.angles_rad, odom)
        scan_ms.append((time.perf_counter() - t0) * 1e3)
        first_ns = scan.stamp_ns if first_ns is None else first_ns
        last_ns = scan.stamp_ns
        if progress is not None and len(scan_ms) % 1000 == 0:
            progress(f"{name}: {len(scan_ms)} scans{_delay_note(slam)}")
    if progress is not None and skipped:
        progress(f"{name}: {skipped} scans skipped (stamp not increasing)")
    if first_ns is None or last_ns is None:
        raise ValueError(f"{name}: no scan to map")
    return (last_ns - first_ns) / 1e9, np.array(scan_ms)


def _delay_note(slam: Slam) -> str:
    fit = slam.odometry_delay
    if fit is None:
        return ""
    return f", odometry {fit.delay_s * 1e3:+.0f} ± {fit.std_s * 1e3:.0f} ms late"


def replay_carmen(
    log_path: str | Path,
    cfg: SlamConfig | None = None,
    out_dir: str | Path | None = None,
    progress: Progress | None = None,
) -> ReplayResult:
    """Map a CARMEN log (``.clf`` / ``.clf.gz``) offline with ``cfg``
    (default :func:`sick_config`: the format says nothing of its scanner)."""
    log = read_carmen(log_path)
    scans = (
        Scan(int(t), r, log.angles_rad)
        for t, r in zip(log.stamps_ns.tolist(), log.ranges_m, strict=True)
    )
    slam = Slam(cfg or sick_config())
    name = Path(log_path).name
    return map_log(slam, scans, log.odometry(), out_dir, progress, name)


def map_log(
    slam: Slam,
    scans: Iterable[Scan],
    odometry: OdometryTrack,
    out_dir: str | Path | None,
    progress: Progress | None,
    name: str,
) -> ReplayResult:
    """Feed, optimise once at the end and :func:`finish`."""
    started = time.perf_counter()
    duration_s, scan_ms = feed(slam, scans, odometry, progress, name)
    slam.optimize()
    return finish(slam, time.perf_counter() - started, duration_s, scan_ms, out_dir)


def finish(
    slam: Slam,
    wall_s: float,
    log_duration_s: float,
    scan_ms: np.ndarray,
    out_dir: str | Path | None,
) -> ReplayResult:
    """The result of an optimised replay; with ``out_dir``, write the
    trajectories of the base and the laser and the map there."""
    fit = slam.odometry_delay
    result = ReplayResult(
        trajectory=slam.poses(),
        grid=slam.grid(),
        stats=slam.stats(),
        wall_s=wall_s,
        log_duration_s=log_duration_s,
        odometry_delay_s=None if fit is None else fit.delay_s,
        scan_ms=scan_ms,
    )
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        write_tum(out / "trajectory.tum", result.trajectory)
        laser = slam.cfg.laser
        mount = np.array([laser.x_m, laser.y_m, laser.yaw_rad])
        write_tum(
            out / "trajectory_laser.tum",
            Trajectory(
                result.trajectory.stamps_ns, compose(result.trajectory.xyyaw, mount)
            ),
        )
        write_map(out / "map", result.grid)
    return result


def write_tum(path: Path, traj: Trajectory) -> None:
    """``stamp_s x y z qx qy qz qw`` per pose, stamps to the microsecond."""
    lines = []
    for stamp, (x, y, yaw) in zip(traj.stamps_ns.tolist(), traj.xyyaw, strict=True):
        us = int(round(stamp / 1000))
        lines.append(
            f"{us // 1_000_000}.{us % 1_000_000:06d} {x:.6f} {y:.6f} 0.000000 "
            f"0.000000 0.000000 {math.sin(yaw / 2):.9f} {math.cos(yaw / 2):.9f}\n"
        )
    write_atomic(path, "".join(lines).encode())


def write_map(stem: Path, grid: MapGrid) -> None:
    """``stem.yaml`` + its PGM as ROS map_saver writes them (through the one map
    writer, ``mecanav.mapfile``), and ``stem.png`` for a person to look at."""
    yaml_path, image_path = save_map(
        GridMap(
            cells=grid.cells,
            resolution_m=grid.resolution_m,
            origin=MapOrigin(x=grid.origin_x_m, y=grid.origin_y_m),
        ),
        stem,
    )
    try:
        from PIL import Image
    except ImportError:
        return
    buf = BytesIO()
    Image.open(image_path).save(buf, format="PNG")
    write_atomic(stem.with_suffix(".png"), buf.getvalue())
