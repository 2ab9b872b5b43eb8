"""``mecanav bench slam``: SLAM over every real lidar log of a datasets folder.

Each sub-folder of the datasets folder (``--datasets DIR``; default
``../shared/datasets`` beside the checkout) that holds a log and a
``<name>.relations`` file is replayed in full, as ``mecanav slam replay``
would with no config, and scored with the relations metric (Kümmerle et al.
2009): a ROS bag (``<name>.clf.orig.bag``) when there is one, else a CARMEN
log (``.clf`` / ``.clf.gz``). Metric names are ``<name>_…`` with the name's
dashes as underscores, except the two logs the first benchmark named
``intel`` and ``csail``.

Then the first ``PERTURBED_SCANS`` scans of each log are mapped as they are
and under each perturbation of :mod:`harness.slam.perturb`, scored on the
relations inside them: ``<log>_<perturbation>_trans_error_m``, and over all
logs ``perturbed_worst_trans_error_m`` and ``perturbed_worst_ratio`` (the
largest perturbed error over its log's unperturbed one; the target is 2).
"""

from __future__ import annotations

import itertools
import resource
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harness.slam.perturb import PERTURBATIONS, LogData
from mecanav.benchmark import Metric, Progress
from services.slam.bags import open_bag, replay_bag
from services.slam.core import Slam
from services.slam.datasets import (
    DatasetError,
    find_datasets,
    read_carmen,
    read_relations,
    relation_errors,
    relations_error,
)
from services.slam.replay import ReplayResult, Scan, map_log, replay_carmen, sick_config

SHORT_NAMES = {"mit-csail": "csail"}
# Targets of the issue that set them (#23): Intel and CSAIL at 2 cm.
TARGETS_M = {"intel": 0.020, "csail": 0.020}
PERTURBED_SCANS = 2000


@dataclass(frozen=True, slots=True)
class Log:
    """A log of the datasets folder and its relations file."""

    name: str
    path: Path
    relations: Path


def find_logs(folder: Path) -> list[Log]:
    """Every ``<name>/<name>.relations`` with a bag or CARMEN log beside it."""
    logs = []
    for relations in sorted(folder.glob("*/*.relations")):
        name = relations.stem
        here = relations.parent
        candidates = [here / f"{name}.clf.orig.bag", here / f"{name}.clf"]
        candidates += sorted(here.glob("*.clf.gz")) + sorted(here.glob("*.bag"))
        found = next((c for c in candidates if c.exists()), None)
        if found is not None:
            logs.append(
                Log(SHORT_NAMES.get(name, name.replace("-", "_")), found, relations)
            )
    return logs


def replay_log(log: Log, progress: Progress) -> ReplayResult:
    """The log mapped as ``mecanav slam replay LOG`` maps it."""
    if log.path.suffix == ".bag":
        return replay_bag(log.path, progress=progress)
    return replay_carmen(log.path, progress=progress)


def run(progress: Progress, datasets: Path | None = None) -> dict[str, Metric]:
    """Replay every log found in full; metric names as docs/benchmarks.md."""
    folder = Path(datasets) if datasets is not None else find_datasets()
    logs = find_logs(folder)
    if not logs:
        raise DatasetError(
            f"expected log folders (<name>/<name>.relations beside a .bag or .clf) "
            f"in {folder}, found none; give --datasets DIR"
        )
    metrics: dict[str, Metric] = {}
    for log in logs:
        metrics.update(score(log, progress))
    metrics.update(perturbed(logs, progress))
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    metrics["peak_rss_mb"] = Metric(
        value=rss_mb, unit="MB", target=1000.0, better="lower"
    )
    return metrics


def score(log: Log, progress: Progress) -> dict[str, Metric]:
    """One log's figures: error, the largest relation error, speed, time per scan."""
    progress(f"{log.name}: {log.path}")
    cpu0 = time.process_time()
    result = replay_log(log, progress)
    cpu_s = time.process_time() - cpu0
    traj = result.trajectory
    relations = read_relations(log.relations)
    err = relations_error(traj.stamps_ns, traj.xyyaw, relations)
    worst_m = float(relation_errors(traj.stamps_ns, traj.xyyaw, relations)[0].max())
    delay = result.odometry_delay_s
    progress(
        f"{log.name}: {err.trans_mean_m:.4f} ± {err.trans_std_m:.4f} m, "
        f"{err.rot_mean_deg:.3f} ± {err.rot_std_deg:.3f} deg over {err.count} "
        f"relations, worst {worst_m:.3f} m; {result.wall_s:.1f} s wall; "
        f"odometry delay {'not fitted' if delay is None else f'{delay:+.3f} s'}; "
        f"{result.stats}"
    )
    n = log.name
    ms = result.scan_ms
    metrics = {
        f"{n}_trans_error_m": Metric(
            value=err.trans_mean_m,
            unit="m",
            target=TARGETS_M.get(n),
            better="lower",
        ),
        f"{n}_trans_error_std_m": Metric(value=err.trans_std_m, unit="m"),
        f"{n}_trans_error_max_m": Metric(
            value=worst_m, unit="m", target=0.5, better="lower"
        ),
        f"{n}_rot_error_deg": Metric(value=err.rot_mean_deg, unit="deg"),
        f"{n}_rot_error_std_deg": Metric(value=err.rot_std_deg, unit="deg"),
        f"{n}_realtime_factor": Metric(
            value=result.realtime_factor, unit="x", target=25.0, better="higher"
        ),
        # Log duration over this process's CPU time: what the wall-clock
        # figure would be on an otherwise idle machine.
        f"{n}_realtime_factor_cpu": Metric(
            value=result.log_duration_s / cpu_s, unit="x"
        ),
        f"{n}_scan_ms_p99": Metric(
            value=float(np.percentile(ms, 99)), unit="ms", target=30.0, better="lower"
        ),
        f"{n}_scan_ms_max": Metric(
            value=float(ms.max()), unit="ms", target=200.0, better="lower"
        ),
        f"{n}_odometry_overruled": Metric(
            value=float(result.stats.odometry_overruled), unit="scans"
        ),
    }
    if delay is not None:
        metrics[f"{n}_odometry_delay_s"] = Metric(value=delay, unit="s")
    return metrics


def load(log: Log, n: int, progress: Progress) -> LogData:
    """The first ``n`` scans of a log in memory, with its odometry and the
    config its replay would use."""
    if log.path.suffix == ".bag":
        with open_bag(log.path, progress=progress) as bag:
            return LogData(list(itertools.islice(bag.scans, n)), bag.odometry, bag.cfg)
    carmen = read_carmen(log.path)
    scans = [
        Scan(int(t), r, carmen.angles_rad)
        for t, r in zip(carmen.stamps_ns[:n].tolist(), carmen.ranges_m[:n], strict=True)
    ]
    return LogData(scans, carmen.odometry(), sick_config())


def perturbed(logs: list[Log], progress: Progress) -> dict[str, Metric]:
    """Each log's first ``PERTURBED_SCANS`` scans, as they are and perturbed."""
    metrics: dict[str, Metric] = {}
    worst_m = worst_ratio = 0.0
    for log in logs:
        data = load(log, PERTURBED_SCANS, progress)
        relations = read_relations(log.relations)
        base = _prefix_error(data, relations)
        metrics[f"{log.name}_prefix_trans_error_m"] = Metric(value=base, unit="m")
        for name, perturb in PERTURBATIONS.items():
            error = _prefix_error(perturb(data, np.random.default_rng(1)), relations)
            progress(f"{log.name} first {len(data.scans)} scans, {name}: {error:.4f} m")
            metrics[f"{log.name}_{name}_trans_error_m"] = Metric(value=error, unit="m")
            worst_m = max(worst_m, error)
            worst_ratio = max(worst_ratio, error / base)
    metrics["perturbed_worst_trans_error_m"] = Metric(value=worst_m, unit="m")
    metrics["perturbed_worst_ratio"] = Metric(
        value=worst_ratio, unit="x", target=2.0, better="lower"
    )
    return metrics


def _prefix_error(data: LogData, relations) -> float:
    result = map_log(Slam(data.cfg), data.scans, data.odometry, None, None, "prefix")
    traj = result.trajectory
    return relations_error(traj.stamps_ns, traj.xyyaw, relations).trans_mean_m
