"""``mecanav bench slam`` and ``mecanav slam replay``: SLAM over real lidar logs.

The benchmark replays the Intel Research Lab and MIT CSAIL CARMEN logs from
``../shared/datasets`` (beside the repository) in full, scores the trajectory
with the relations metric (Kümmerle et al. 2009) and times the replay against
the log's own duration.
"""

from __future__ import annotations

import math
import resource
import time
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path

from mecanav.benchmark import Metric, Progress
from mecanav.mapfile import GridMap, MapOrigin, save_map, write_atomic
from services.slam.config import SlamConfig
from services.slam.core import OccupancyGrid, Pose2D, Slam, SlamStats, Trajectory
from services.slam.datasets import (
    LaserLog,
    find_datasets,
    read_carmen,
    read_relations,
    relations_error,
)

DATASETS = find_datasets()
INTEL_LOG = DATASETS / "intel" / "intel.recon.clf.gz"
INTEL_RELATIONS = DATASETS / "intel" / "intel.relations"
CSAIL_LOG = DATASETS / "mit-csail" / "mit-csail.clf"
CSAIL_RELATIONS = DATASETS / "mit-csail" / "mit-csail.relations"


def dataset_config() -> SlamConfig:
    """The config the benchmark uses: the defaults, but for SICK LMS scanners
    (0.1-80 m) instead of the Delta-2A (0.13-8 m)."""
    return SlamConfig(laser_min_dist=0.1, laser_max_dist=20.0)


@dataclass(frozen=True, slots=True)
class ReplayResult:
    """What a replay produced: every scan's pose, the map, and how long it took."""

    trajectory: Trajectory
    grid: OccupancyGrid
    stats: SlamStats
    wall_s: float
    log_duration_s: float

    @property
    def realtime_factor(self) -> float:
        return self.log_duration_s / self.wall_s


def run_log(
    log: LaserLog,
    cfg: SlamConfig,
    progress: Progress | None = None,
    name: str = "log",
    max_scans: int | None = None,
) -> tuple[Slam, float]:
    """Feed a log's scans (with their odometry) through a Slam, optimise at the
    end; returns the Slam and the wall time of the processing, s."""
    slam = Slam(cfg)
    n = len(log.stamps_ns) if max_scans is None else min(max_scans, len(log.stamps_ns))
    t0 = time.perf_counter()
    cpu0 = time.process_time()
    for i in range(n):
        odom = log.odom_xyyaw[i]
        slam.add_scan(
            int(log.stamps_ns[i]),
            log.ranges_m[i],
            log.angles_rad,
            Pose2D(float(odom[0]), float(odom[1]), float(odom[2])),
        )
        if progress is not None and (i + 1) % 2000 == 0:
            progress(f"{name}: {i + 1}/{n} scans, {time.perf_counter() - t0:.1f} s")
    slam.optimize()
    if progress is not None:
        progress(f"{name}: {time.process_time() - cpu0:.1f} s of CPU")
    return slam, time.perf_counter() - t0


def replay(
    log_path: str | Path,
    out_dir: str | Path | None = None,
    cfg: SlamConfig | None = None,
    progress: Progress | None = None,
) -> ReplayResult:
    """Map a CARMEN log (``.clf`` / ``.clf.gz``) offline.

    With ``out_dir``, writes ``trajectory.tum`` (one line per scan, stamped
    with the scan's stamp), ``map.yaml`` + ``map.pgm`` (ROS map_server) and
    ``map.png``.
    """
    log = read_carmen(log_path)
    slam, wall_s = run_log(log, cfg or dataset_config(), progress, Path(log_path).name)
    n = len(log.stamps_ns)
    duration_s = float(log.stamps_ns[n - 1] - log.stamps_ns[0]) * 1e-9
    return finish(slam, wall_s, duration_s, out_dir)


def finish(
    slam: Slam, wall_s: float, log_duration_s: float, out_dir: str | Path | None
) -> ReplayResult:
    """The result of an optimised replay; with ``out_dir``, write
    ``trajectory.tum`` and ``map.yaml`` / ``map.pgm`` / ``map.png`` there."""
    result = ReplayResult(
        trajectory=slam.poses(),
        grid=slam.grid(),
        stats=slam.stats(),
        wall_s=wall_s,
        log_duration_s=log_duration_s,
    )
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        write_tum(out / "trajectory.tum", result.trajectory)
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


def write_map(stem: Path, grid: OccupancyGrid) -> None:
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


def _score(log_path: Path, rel_path: Path, progress: Progress, name: str):
    log = read_carmen(log_path)
    progress(f"{name}: {len(log.stamps_ns)} scans, {log.duration_s:.0f} s of log")
    cpu0 = time.process_time()
    slam, wall_s = run_log(log, dataset_config(), progress, name)
    cpu_s = time.process_time() - cpu0
    traj = slam.poses()
    err = relations_error(traj.stamps_ns, traj.xyyaw, read_relations(rel_path))
    progress(
        f"{name}: {err.trans_mean_m:.4f} ± {err.trans_std_m:.4f} m, "
        f"{err.rot_mean_deg:.3f} ± {err.rot_std_deg:.3f} deg over {err.count} "
        f"relations; {wall_s:.1f} s wall; {slam.stats()}"
    )
    return err, wall_s, cpu_s, log.duration_s, len(log.stamps_ns)


def run(progress: Progress) -> dict[str, Metric]:
    """Replay both logs in full; metric names as BENCHMARKS.md."""
    for path in (INTEL_LOG, INTEL_RELATIONS, CSAIL_LOG, CSAIL_RELATIONS):
        if not path.exists():
            raise FileNotFoundError(f"expected the shared dataset file {path}")
    intel, intel_wall, intel_cpu, intel_dur, intel_n = _score(
        INTEL_LOG, INTEL_RELATIONS, progress, "intel"
    )
    csail, csail_wall, _, csail_dur, csail_n = _score(
        CSAIL_LOG, CSAIL_RELATIONS, progress, "csail"
    )
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {
        "intel_trans_error_m": Metric(
            value=intel.trans_mean_m, unit="m", target=0.05, better="lower"
        ),
        "intel_trans_error_std_m": Metric(value=intel.trans_std_m, unit="m"),
        "intel_rot_error_deg": Metric(
            value=intel.rot_mean_deg, unit="deg", target=1.0, better="lower"
        ),
        "intel_rot_error_std_deg": Metric(value=intel.rot_std_deg, unit="deg"),
        "csail_trans_error_m": Metric(
            value=csail.trans_mean_m, unit="m", target=0.04, better="lower"
        ),
        "csail_trans_error_std_m": Metric(value=csail.trans_std_m, unit="m"),
        "csail_rot_error_deg": Metric(value=csail.rot_mean_deg, unit="deg"),
        "csail_rot_error_std_deg": Metric(value=csail.rot_std_deg, unit="deg"),
        "intel_realtime_factor": Metric(
            value=intel_dur / intel_wall, unit="x", target=20.0, better="higher"
        ),
        # Log duration over this process's CPU time: what the wall-clock
        # figure would be on an otherwise idle machine.
        "intel_realtime_factor_cpu": Metric(value=intel_dur / intel_cpu, unit="x"),
        "csail_realtime_factor": Metric(value=csail_dur / csail_wall, unit="x"),
        "intel_scans_per_s": Metric(value=intel_n / intel_wall, unit="1/s"),
        "csail_scans_per_s": Metric(value=csail_n / csail_wall, unit="1/s"),
        "peak_rss_mb": Metric(value=rss_mb, unit="MB", target=1500.0, better="lower"),
    }
