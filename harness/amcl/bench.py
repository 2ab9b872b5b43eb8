"""``mecanav bench amcl``: update time; tracking, global, kidnap in the simulator.

The contract's localization metrics (docs/benchmarks.md) come from the real
stack in the simulator (:mod:`harness.amcl.simbench`: sim with the firmware,
base_driver, lidar, imu_bridge, fusion and amcl as processes, on the lab
and on the office corridor loop, each on its world's map file): the worst
world's figures (global trials pooled), and each world's as
``<world>_<metric>``. The same figures on the synthetic lab of
:mod:`harness.amcl.scenario` (ray-cast scans, noisy odometry, no
processes; 20 global seeds and the corridor) follow as ``synthetic_*``.
``update_ms_median`` times the filter alone, 2000 particles × 60 beams.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import msgspec
import numpy as np

from harness.amcl import scenario as sc
from harness.amcl import simbench
from mecanav.benchmark import Metric, Progress
from mecanav.mapfile import load_map
from mecanav.robot import RobotDescription
from mecanav.se2 import Pose2
from mecanav.shared_data import find_shared
from services.amcl.config import AmclConfig, InitialPose
from services.amcl.core import Amcl, LocalizationMap, prepare_grid


@dataclass(frozen=True)
class Plan:
    """What the bench drives and how it judges (the issue's thresholds)."""

    tour_m: float = 54.0  # 3 minutes at 0.3 m/s
    global_seeds: int = 20
    global_budget_m: float = 10.0
    wrong_m: float = 0.5
    kidnap_seeds: int = 5
    kidnap_budget_m: float = 30.0
    recovered_m: float = 0.3
    recovered_rad: float = math.radians(10.0)
    timed_updates: int = 200
    symmetric_seeds: int = 10
    symmetric_tour_m: float = 12.0
    wrong_pose_seeds: int = 10
    wrong_pose_tour_m: float = 20.0
    map_seeds: int = 20


def _setup(cfg: AmclConfig) -> tuple[LocalizationMap, Pose2]:
    m = RobotDescription().laser
    return sc.lab_map().grid(cfg), Pose2(x=m.x, y=m.y, yaw=m.yaw)


def _with_pose(
    cfg: AmclConfig, pose: np.ndarray, std_m: float, std_rad: float
) -> AmclConfig:
    ip = InitialPose(
        x=float(pose[0]),
        y=float(pose[1]),
        yaw=float(pose[2]),
        std_x_m=std_m,
        std_y_m=std_m,
        std_yaw_rad=std_rad,
    )
    return msgspec.structs.replace(cfg, use_initial_pose=True, initial_pose=ip)


def _loop_length(waypoints: np.ndarray) -> float:
    loop = np.vstack([waypoints, waypoints[:1]])
    return float(np.hypot(*np.diff(loop, axis=0).T).sum())


def update_ms(
    cfg: AmclConfig, grid: LocalizationMap, mount: Pose2, plan: Plan
) -> float:
    """Median time of one filter update, 2000 particles × 60 beams, none gated."""
    fixed = msgspec.structs.replace(
        cfg, filter=msgspec.structs.replace(cfg.filter, min_particles=2000)
    )
    rng = np.random.default_rng(7)
    # 0.25 m between scans, so that every scan passes the 0.2 m gate.
    truth = sc.drive(sc.LAB_LOOP, 0.25 * (plan.timed_updates + 10), rate_hz=1.2)
    tour = sc.simulate(grid, truth, mount, rng)
    amcl = Amcl(_with_pose(fixed, truth[0], 0.1, 0.05), grid, mount, rng)
    times = []
    for i in range(len(truth)):
        odom = Pose2.from_array(tour.odom[i])
        scan = tour.scan(i)
        t0 = time.perf_counter()
        ran = amcl.update(odom, scan)
        dt = time.perf_counter() - t0
        if ran is not None and i > 0:
            times.append(dt)
    return 1e3 * float(np.median(times))


def tracking(
    cfg: AmclConfig, grid: LocalizationMap, mount: Pose2, plan: Plan
) -> sc.TrackError:
    """Errors over a 3-minute tour from a rough initial pose, after convergence."""
    rng = np.random.default_rng(11)
    truth = sc.drive(sc.LAB_LOOP, plan.tour_m)
    tour = sc.simulate(grid, truth, mount, rng)
    start = truth[0] + np.array([0.15, -0.1, 0.08])
    amcl = Amcl(_with_pose(cfg, start, 0.25, 0.15), grid, mount, rng)
    track = sc.run(amcl, tour)
    first = int(np.argmax(track.converged)) if track.converged.any() else len(truth)
    err = sc.errors(track, tour)
    return sc.TrackError(xy_m=err.xy_m[first:], yaw_rad=err.yaw_rad[first:])


def global_runs(
    cfg: AmclConfig,
    grid: LocalizationMap,
    mount: Pose2,
    plan: Plan,
    progress: Progress,
    waypoints: np.ndarray = sc.LAB_LOOP,
) -> np.ndarray:
    """Per seed: travel (m) until a correct convergence, inf if none or ever wrong."""
    loop = _loop_length(waypoints)
    travel = []
    for seed in range(plan.global_seeds):
        rng = np.random.default_rng(1000 + seed)
        truth = sc.drive(
            waypoints,
            plan.global_budget_m + 2.0,
            start_m=loop * seed / plan.global_seeds,
        )
        tour = sc.simulate(grid, truth, mount, rng)
        track = sc.run(Amcl(cfg, grid, mount, rng), tour)
        err = sc.errors(track, tour)
        wrong = sc.confidently_wrong(track, err, plan.wrong_m)
        ok = np.flatnonzero(track.converged)
        t = float(tour.travel_m[ok[0]]) if ok.size and not wrong else math.inf
        travel.append(t)
        progress(f"amcl global seed {seed}: converged after {t:.1f} m")
    return np.array(travel)


def kidnap_runs(
    cfg: AmclConfig, grid: LocalizationMap, mount: Pose2, plan: Plan, progress: Progress
) -> np.ndarray:
    """Per seed: travel (m) after a kidnap until converged near the truth again."""
    travel = []
    for seed in range(plan.kidnap_seeds):
        rng = np.random.default_rng(2000 + seed)
        before = sc.drive(sc.LAB_LOOP, 5.0, start_m=5.0 * seed)
        after = sc.drive(sc.LAB_LOOP, plan.kidnap_budget_m, start_m=5.0 * seed + 12.0)
        truth = np.vstack([before, after])
        k = len(before)
        tour = sc.simulate(grid, truth, mount, rng, kidnap_at=k)
        amcl = Amcl(_with_pose(cfg, truth[0], 0.1, 0.05), grid, mount, rng)
        track = sc.run(amcl, tour)
        err = sc.errors(track, tour)
        ok = (
            track.converged
            & (err.xy_m < plan.recovered_m)
            & (err.yaw_rad < plan.recovered_rad)
        )
        hit = np.flatnonzero(ok[k:])
        t = (
            float(tour.travel_m[k + hit[0]] - tour.travel_m[k])
            if hit.size
            else math.inf
        )
        travel.append(t)
        progress(f"amcl kidnap seed {seed}: recovered after {t:.1f} m")
    return np.array(travel)


@dataclass(frozen=True)
class SymmetricFigures:
    """Global searches in a room the same turned by 180°: how many converged
    at all (no scan can justify it), how many of those were wrong, and how
    many ended saying "ambiguous" with a hypothesis on each half."""

    converged: int
    confidently_wrong: int
    ambiguous_both: int


def _spread_tour(
    grid: LocalizationMap,
    mount: Pose2,
    waypoints: np.ndarray,
    distance_m: float,
    seed: int,
    index: int,
    count: int,
) -> tuple[np.ndarray, sc.Tour, np.random.Generator]:
    """Trial ``index`` of ``count``: a drive starting that far round the
    loop, its scans and odometry, and the trial's random generator."""
    rng = np.random.default_rng(seed)
    loop = _loop_length(waypoints)
    truth = sc.drive(waypoints, distance_m, start_m=loop * index / count)
    return truth, sc.simulate(grid, truth, mount, rng), rng


def symmetric_runs(
    cfg: AmclConfig, mount: Pose2, plan: Plan, progress: Progress
) -> SymmetricFigures:
    grid = sc.symmetric_map().grid(cfg)
    converged = wrong = both = 0
    for seed in range(plan.symmetric_seeds):
        truth, tour, rng = _spread_tour(
            grid,
            mount,
            sc.SYMMETRIC_LOOP,
            plan.symmetric_tour_m,
            3000 + seed,
            seed,
            plan.symmetric_seeds,
        )
        amcl = Amcl(cfg, grid, mount, rng)
        track = sc.run(amcl, tour)
        err = sc.errors(track, tour)
        converged += bool(track.converged.any())
        wrong += sc.confidently_wrong(track, err, plan.wrong_m)
        places = (truth[-1], sc.symmetric_twin(truth[-1]))
        hyps = amcl.estimate.hypotheses
        both += amcl.estimate.state == "ambiguous" and all(
            min(np.hypot(h.mean.x - p[0], h.mean.y - p[1]) for h in hyps) < plan.wrong_m
            for p in places
        )
        progress(f"amcl symmetric seed {seed}: ended {amcl.estimate.state}")
    return SymmetricFigures(converged, wrong, both)


def wrong_pose_runs(
    cfg: AmclConfig, grid: LocalizationMap, mount: Pose2, plan: Plan, progress: Progress
) -> tuple[np.ndarray, np.ndarray, int]:
    """An initial pose 2 m to the robot's side and 90° off (on the map: one
    off it is refused), per seed: travel
    until "lost" is said, until converged near the truth again (inf if
    never), and how many runs said "converged" while wrong."""
    noticed, recovered, wrong = [], [], 0
    for seed in range(plan.wrong_pose_seeds):
        truth, tour, rng = _spread_tour(
            grid,
            mount,
            sc.LAB_LOOP,
            plan.wrong_pose_tour_m,
            4000 + seed,
            seed,
            plan.wrong_pose_seeds,
        )
        click = sc.misplaced_click(grid, truth[0])
        track = sc.run(Amcl(_with_pose(cfg, click, 0.25, 0.15), grid, mount, rng), tour)
        err = sc.errors(track, tour)
        wrong += sc.confidently_wrong(track, err, plan.wrong_m)
        lost = np.flatnonzero(track.state == "lost")
        back = np.flatnonzero(track.converged & (err.xy_m < plan.recovered_m))
        noticed.append(float(tour.travel_m[lost[0]]) if lost.size else math.inf)
        recovered.append(float(tour.travel_m[back[0]]) if back.size else math.inf)
        progress(
            f"amcl wrong initial pose seed {seed}: lost after {noticed[-1]:.1f} m, "
            f"converged again after {recovered[-1]:.1f} m"
        )
    return np.array(noticed), np.array(recovered), wrong


@dataclass(frozen=True)
class MapFigures:
    """Global searches on a map file: per trial the travel until converged
    near the truth (inf if not within the budget or wrong first), how many
    said converged while wrong, how many ended saying ambiguous."""

    converge_m: np.ndarray
    confidently_wrong: int
    ambiguous: int


def map_runs(
    cfg: AmclConfig, path: Path, mount: Pose2, plan: Plan, progress: Progress
) -> MapFigures:
    """Global localization on any map_server map, from ray-cast scans.

    Each trial drives a random tour of the map's free space (out and back,
    0.4 m clear of walls and unknown cells) with the synthetic robot's
    noise, from no pose, for the budget and 2 m more.
    """
    loaded = load_map(path)
    o = loaded.origin
    origin = Pose2(x=o.x, y=o.y, yaw=o.yaw)
    grid = prepare_grid(loaded.cells, loaded.resolution_m, origin, cfg)
    travel, wrong, ambiguous = [], 0, 0
    for seed in range(plan.map_seeds):
        rng = np.random.default_rng(5000 + seed)
        waypoints = sc.random_tour(grid, rng, plan.global_budget_m + 4.0)
        truth = sc.drive(waypoints, plan.global_budget_m + 2.0)
        tour = sc.simulate(grid, truth, mount, rng)
        amcl = Amcl(cfg, grid, mount, rng)
        track = sc.run(amcl, tour)
        err = sc.errors(track, tour)
        flagged = np.flatnonzero(track.converged)
        bad = bool(flagged.size) and err.xy_m[flagged[0]] > plan.wrong_m
        wrong += sc.confidently_wrong(track, err, plan.wrong_m)
        ambiguous += amcl.estimate.state == "ambiguous"
        t = float(tour.travel_m[flagged[0]]) if flagged.size and not bad else math.inf
        travel.append(t)
        progress(f"amcl {path.stem} seed {seed}: converged after {t:.1f} m")
    return MapFigures(np.array(travel), wrong, ambiguous)


def on_maps(progress: Progress, folder: Path, plan: Plan) -> dict[str, Metric]:
    """Every map of ``folder`` (each ``*.yaml`` below it) as ``<map>_*``."""
    cfg = AmclConfig()
    m = RobotDescription().laser
    mount = Pose2(x=m.x, y=m.y, yaw=m.yaw)
    metrics: dict[str, Metric] = {}
    for path in sorted(folder.rglob("*.yaml")):
        progress(f"amcl: global localization on {path}")
        fig = map_runs(cfg, path, mount, plan, progress)
        done = fig.converge_m[np.isfinite(fig.converge_m)]
        success = fig.converge_m <= plan.global_budget_m
        name = path.stem
        metrics |= {
            f"{name}_global_success_rate": Metric(
                value=float(success.mean()), unit="", target=0.9, better="higher"
            ),
            f"{name}_confidently_wrong": Metric(
                value=float(fig.confidently_wrong), unit="", target=0, better="lower"
            ),
            f"{name}_ambiguous": Metric(value=float(fig.ambiguous), unit=""),
            f"{name}_converge_travel_m_median": Metric(
                value=float(np.median(done)) if done.size else math.inf,
                unit="m",
                better="lower",
            ),
        }
    return metrics


def synthetic(progress: Progress, plan: Plan = Plan()) -> dict[str, Metric]:
    """The synthetic-lab figures (no processes), named ``synthetic_*``."""
    cfg = AmclConfig()
    grid, mount = _setup(cfg)
    progress("amcl synthetic: tracking tour")
    err = tracking(cfg, grid, mount, plan)
    progress("amcl synthetic: global localization")
    glob = global_runs(cfg, grid, mount, plan, progress)
    progress("amcl synthetic: kidnap")
    kid = kidnap_runs(cfg, grid, mount, plan, progress)
    progress("amcl synthetic: global localization in the corridor")
    corridor = sc.corridor_map().grid(cfg)
    glob_c = global_runs(cfg, corridor, mount, plan, progress, sc.CORRIDOR_LOOP)
    progress("amcl synthetic: global localization in a symmetric room")
    sym = symmetric_runs(cfg, mount, plan, progress)
    progress("amcl synthetic: a wrong initial pose")
    noticed, recovered, wrong_pose = wrong_pose_runs(cfg, grid, mount, plan, progress)
    success = np.isfinite(glob) & (glob <= plan.global_budget_m)
    success_c = np.isfinite(glob_c) & (glob_c <= plan.global_budget_m)
    return {
        "synthetic_tracking_error_mean_m": Metric(
            value=float(err.xy_m.mean()), unit="m", target=0.05, better="lower"
        ),
        "synthetic_tracking_error_mean_deg": Metric(
            value=float(np.degrees(err.yaw_rad.mean())),
            unit="deg",
            target=2.0,
            better="lower",
        ),
        "synthetic_tracking_error_max_m": Metric(
            value=float(err.xy_m.max()), unit="m", target=0.20, better="lower"
        ),
        "synthetic_global_success_rate": Metric(
            value=float(success.mean()), unit="", target=0.9, better="higher"
        ),
        "synthetic_global_converge_m_median": Metric(
            value=float(np.median(glob)), unit="m", better="lower"
        ),
        "synthetic_corridor_global_success_rate": Metric(
            value=float(success_c.mean()), unit="", target=0.9, better="higher"
        ),
        "synthetic_kidnap_recovery_m": Metric(
            value=float(np.median(kid)), unit="m", target=15.0, better="lower"
        ),
        "synthetic_symmetric_converged": Metric(
            value=float(sym.converged), unit="", target=0.0, better="lower"
        ),
        "synthetic_symmetric_confidently_wrong": Metric(
            value=float(sym.confidently_wrong), unit="", target=0.0, better="lower"
        ),
        "synthetic_symmetric_ambiguous_rate": Metric(
            value=sym.ambiguous_both / plan.symmetric_seeds,
            unit="",
            target=0.9,
            better="higher",
        ),
        "synthetic_wrong_pose_noticed_m_median": Metric(
            value=float(np.median(noticed)), unit="m", target=3.0, better="lower"
        ),
        "synthetic_wrong_pose_recovered_rate": Metric(
            value=float(np.isfinite(recovered).mean()),
            unit="",
            target=1.0,
            better="higher",
        ),
        "synthetic_wrong_pose_recovered_m_median": Metric(
            value=float(np.median(recovered)), unit="m", better="lower"
        ),
        "synthetic_wrong_pose_confidently_wrong": Metric(
            value=float(wrong_pose), unit="", target=0.0, better="lower"
        ),
    }


def _world_metrics(
    fig: simbench.SimFigures, plan: simbench.SimPlan
) -> dict[str, Metric]:
    """One world's contract figures, named as docs/benchmarks.md, plus diagnostics."""
    success = np.isfinite(fig.global_m) & (fig.global_m <= plan.global_budget_m)
    finite = fig.global_m[np.isfinite(fig.global_m)]
    return {
        "tracking_error_mean_m": Metric(
            value=float(fig.xy_m.mean()), unit="m", target=0.05, better="lower"
        ),
        "tracking_error_mean_deg": Metric(
            value=float(np.degrees(fig.yaw_rad.mean())),
            unit="deg",
            target=2.0,
            better="lower",
        ),
        "tracking_error_max_m": Metric(
            value=float(fig.xy_m.max()), unit="m", target=0.20, better="lower"
        ),
        "global_success_rate": Metric(
            value=float(success.mean()), unit="", target=0.9, better="higher"
        ),
        "global_trials": Metric(value=float(fig.global_m.size), unit=""),
        "global_confidently_wrong": Metric(
            value=float(fig.global_wrong.sum()), unit="", target=0, better="lower"
        ),
        "global_converge_m_median": Metric(
            value=float(np.median(finite)) if finite.size else math.inf,
            unit="m",
            better="lower",
        ),
        "kidnap_recovery_m": Metric(
            value=float(np.median(fig.kidnap_m)), unit="m", target=15.0, better="lower"
        ),
        "sim_bench_wall_s": Metric(value=fig.wall_s, unit="s"),
        "sim_lag_warnings": Metric(value=float(fig.hiccups["sim"]), unit=""),
        "collisions": Metric(value=float(fig.hiccups["collisions"]), unit=""),
        "base_driver_reconnects": Metric(
            value=float(fig.hiccups["base_driver"]), unit=""
        ),
    }


def in_simulator(
    progress: Progress, plan: simbench.SimPlan | None = None
) -> dict[str, Metric]:
    """The contract's localization figures, from the real stack in the simulator."""
    plan = plan or simbench.SimPlan()
    return combined(simbench.measure(progress, plan), plan)


def combined(
    figs: dict[str, simbench.SimFigures], plan: simbench.SimPlan
) -> dict[str, Metric]:
    """Every world's figures as ``<world>_<metric>``, and the contract's.

    The unprefixed contract figures are the worst world's (tracking, kidnap)
    or all worlds' trials pooled (global localization), so that a target met
    means met in every world.
    """
    per = {world: _world_metrics(fig, plan) for world, fig in figs.items()}
    glob = np.concatenate([f.global_m for f in figs.values()])
    wrong = np.concatenate([f.global_wrong for f in figs.values()])
    success = np.isfinite(glob) & (glob <= plan.global_budget_m)
    finite = glob[np.isfinite(glob)]

    def worst(name: str) -> Metric:
        values = [m[name] for m in per.values()]
        pick = max if values[0].better == "lower" else min
        return pick(values, key=lambda m: m.value)

    metrics = {
        name: worst(name)
        for name in (
            "tracking_error_mean_m",
            "tracking_error_mean_deg",
            "tracking_error_max_m",
            "kidnap_recovery_m",
        )
    }
    metrics |= {
        "global_success_rate": Metric(
            value=float(success.mean()), unit="", target=0.9, better="higher"
        ),
        "global_trials": Metric(value=float(glob.size), unit=""),
        "global_confidently_wrong": Metric(
            value=float(wrong.sum()), unit="", target=0, better="lower"
        ),
        "global_converge_m_median": Metric(
            value=float(np.median(finite)) if finite.size else math.inf,
            unit="m",
            better="lower",
        ),
        "sim_bench_wall_s": Metric(
            value=sum(f.wall_s for f in figs.values()), unit="s"
        ),
    }
    for world, m in per.items():
        metrics |= {f"{world}_{name}": metric for name, metric in m.items()}
    return metrics


def run(
    progress: Progress,
    plan: Plan = Plan(),
    speed: float = 1.0,
    maps: Path | None = None,
) -> dict[str, Metric]:
    """Update timing, the stack in the simulator at ``speed``, synthetic
    trials, and global localization on every map of ``maps`` (default
    ``../shared/maps`` beside the checkout, when there is one)."""
    cfg = AmclConfig()
    grid, mount = _setup(cfg)
    progress("amcl: timing updates (2000 particles x 60 beams)")
    ms = update_ms(cfg, grid, mount, plan)
    metrics = {
        "update_ms_median": Metric(value=ms, unit="ms", target=5.0, better="lower")
    }
    metrics.update(in_simulator(progress, simbench.SimPlan(speed=speed)))
    metrics.update(synthetic(progress, plan))
    folder = maps if maps is not None else find_shared("maps")
    if folder.is_dir():
        metrics.update(on_maps(progress, folder, plan))
    else:
        progress(f"amcl: no maps at {folder} (give --maps DIR)")
    metrics["speed"] = Metric(value=speed, unit="x")
    return metrics
