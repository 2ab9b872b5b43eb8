"""One demo run: start everything, run the phases, score, write the report."""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harness.sim_config import still_world
from harness.stack import free_port
from mecanav.benchmark import Metric
from mecanav.config import load_config
from mecanav.mapfile import GridMap, load_map
from mecanav.se2 import Pose2
from services.sim.worlds import load_world

from . import phases, report
from .cpu import cpu_metrics
from .errors import DemoError
from .frames import MapFrame
from .recorder import Recorder
from .scenario import scenario
from .score import score_map
from .services import DemoStack, demo_config

log = logging.getLogger(__name__)

Progress = Callable[[str], None]


@dataclass(frozen=True)
class DemoOptions:
    world: str = "lab"
    speed: float = 1.0
    """Simulated seconds per wall second; 0 runs as fast as the machine can."""
    out: Path = Path("out/demo")
    seed: int = 0
    console_port: int = 0
    """0: a free port."""
    headless: bool = False
    """No interactive waits: without it, a demo on a terminal keeps the stack
    (and the console) up after the last goal until Enter."""
    explore_budget_s: float = 300.0
    localize_timeout_s: float = 90.0
    localize_settle_s: float = 10.0
    goal_timeout_s: float = 150.0
    goal_tolerance_m: float = 0.20
    """A goal counts as reached when the planner succeeded and the true pose is
    this close: the planner's 5 cm in AMCL's frame plus AMCL's own error on
    the SLAM-built map against the world (2–12 cm over four runs with
    de-skewed scans; 5–19 cm before)."""
    goal_yaw_tolerance_deg: float = 10.0
    start_timeout_s: float = 120.0
    explore_clearance_m: float = 0.35
    explore_passes: int = 3
    seed_free_m2: float = 4.0
    """Free space SLAM's map must show before the explorer starts (m²)."""


def run_demo(options: DemoOptions, progress: Progress) -> dict[str, Metric]:
    """Run the demo; writes ``options.out/report.json`` and ``report.html``."""
    wall_started = time.monotonic()
    out = options.out.resolve()
    run_dir = out / "run"
    run_dir.mkdir(parents=True, exist_ok=True)
    plan = scenario(options.world)
    world_file = still_world(options.world, run_dir)
    loaded = load_world(world_file)
    console_port = options.console_port or free_port()
    config_path = demo_config(
        run_dir, free_port(), console_port,
        world=str(world_file), speed=options.speed, seed=options.seed,
        explore_clearance_m=options.explore_clearance_m, map_dir=out,
    )  # fmt: skip
    config = load_config(config_path)
    recorder = Recorder()
    progress(
        f"starting the simulator ({options.world}, "
        f"{f'{options.speed:g}x' if options.speed else 'flat out'}) and the services"
    )
    with DemoStack(run_dir, config_path, options.start_timeout_s) as stack:
        node = stack.node
        recorder.attach(node)
        stack.start("slam")
        frame = _slam_frame(node, recorder, options.start_timeout_s)
        console = f"http://127.0.0.1:{console_port}/"
        progress(f"console: {console}  (logs in {run_dir}/logs)")
        progress("phase 1/4: exploring and mapping with SLAM")
        exploration_s = phases.explore(
            config, stack, options.explore_budget_s, options.seed_free_m2,
            options.explore_passes, progress,
        )  # fmt: skip
        stack.check()
        progress(f"phase 1/4 done: explored in {exploration_s:.0f} s of sim time")
        map_yaml = phases.save_map(node)
        progress(f"phase 2/4 done: map saved as {map_yaml}")
        amcl_started_ns = node.clock.now_ns()
        progress("phase 3/4: AMCL on the saved map, no initial pose; turning")
        loc = phases.localize(
            stack, recorder, frame, map_yaml,
            options.localize_timeout_s, options.localize_settle_s,
        )  # fmt: skip
        progress(
            f"phase 3/4 done: {'converged' if loc.converged else 'NOT converged'} "
            f"after {loc.time_s:.0f} s, error {loc.error_m * 100:.1f} cm, "
            f"{loc.yaw_error_deg:.1f}°"
        )
        progress(f"phase 4/4: {len(plan.goals)} goals, boxes not in the map")
        outcomes = phases.navigate(
            stack, recorder, frame, plan, options.goal_timeout_s, progress
        )
        truth = recorder.truth_array()
        with recorder.lock:
            amcl = np.array(recorder.amcl, dtype=float).reshape(-1, 4)
            collisions = list(recorder.collisions)
        stack.meter.sample()
        usage = stack.meter.usage()
        if not options.headless and sys.stdin.isatty():
            progress(f"done; the console stays up at {console}: press Enter to stop")
            sys.stdin.readline()
    built = load_map(map_yaml)
    # The truth: the map's walls plus the world's fixed obstacles (the chair,
    # the cupboard) that SLAM maps too; the boxes spawned later are not in it.
    truth_grid = GridMap(
        cells=loaded.world.occupancy_at(0.0),
        resolution_m=loaded.grid.resolution_m,
        origin=loaded.grid.origin,
    )
    score = score_map(truth_grid, built, frame)
    reached = [
        o
        for o in outcomes
        if o.state == "succeeded"
        and o.error_m <= options.goal_tolerance_m
        and o.yaw_error_deg <= options.goal_yaw_tolerance_deg
    ]
    amcl = amcl[amcl[:, 0] >= amcl_started_ns]
    error_t, error_m = _amcl_errors(amcl, truth, frame)
    metrics = {
        "map_agreement": Metric(
            value=score.agreement, unit="ratio", target=0.90, better="higher"
        ),
        "map_agreement_free": Metric(value=score.free_agreement, unit="ratio"),
        "map_agreement_occupied": Metric(value=score.occupied_agreement, unit="ratio"),
        "exploration_s": Metric(value=exploration_s, unit="s", better="lower"),
        "localization_converged": Metric(
            value=float(loc.converged), unit="bool", target=1.0, better="higher"
        ),
        "localization_time_s": Metric(value=loc.time_s, unit="s", better="lower"),
        "localization_error_m": Metric(value=loc.error_m, unit="m", better="lower"),
        "localization_yaw_error_deg": Metric(
            value=loc.yaw_error_deg, unit="deg", better="lower"
        ),
        "goals_total": Metric(value=len(outcomes), unit="count"),
        "goals_succeeded": Metric(
            value=sum(o.state == "succeeded" for o in outcomes),
            unit="count",
            target=len(outcomes),
            better="higher",
        ),
        "final_error_max_m": Metric(
            value=max(o.error_m for o in outcomes), unit="m", better="lower"
        ),
        "goals_reached": Metric(
            value=len(reached), unit="count", target=len(outcomes), better="higher"
        ),
        "final_error_median_m": Metric(
            value=float(np.median([o.error_m for o in outcomes])),
            unit="m",
            target=options.goal_tolerance_m,
            better="lower",
        ),  # fmt: skip
        "final_yaw_error_median_deg": Metric(
            value=float(np.median([o.yaw_error_deg for o in outcomes])),
            unit="deg",
            target=options.goal_yaw_tolerance_deg,
            better="lower",
        ),  # fmt: skip
        "goal_time_median_s": Metric(
            value=float(np.median([o.time_s for o in outcomes])), unit="s"
        ),
        "collisions": Metric(
            value=len(collisions), unit="count", target=0.0, better="lower"
        ),
        "wall_s": Metric(
            value=time.monotonic() - wall_started, unit="s", better="lower"
        ),
        **cpu_metrics(usage),
    }
    report.write(
        out,
        metrics,
        report.Pictures(
            truth_grid=truth_grid,
            score=score,
            path_xy=truth[:, 1:3],
            error_t_s=error_t,
            error_m=error_m,
            goals_xy=np.array([(g.x, g.y) for g in plan.goals]),
            spawns=[(s.x, s.y, s.length_m, s.width_m) for s in plan.spawns],
        ),
        outcomes,
        options.world,
    )
    progress(
        f"report: {out / 'report.html'} (map agreement {score.agreement:.1%}, "
        f"{len(reached)}/{len(outcomes)} goals, {len(collisions)} collisions, "
        f"{metrics['wall_s'].value:.0f} s)"
    )
    return metrics


def _slam_frame(node, recorder: Recorder, timeout_s: float) -> MapFrame:
    """SLAM's map frame in the world, from its first pose and the truth then
    (its frame need not be the start pose: odometry's heading may not start
    at 0)."""
    first = node.latest(node.keys.slam_pose)
    deadline = time.monotonic() + timeout_s
    while first.value is None:
        if time.monotonic() > deadline:
            raise DemoError(f"no slam/pose within {timeout_s:.0f} s")
        time.sleep(0.1)
    pose = first.value
    p = pose.pose.pose.to_2d()
    truth = recorder.truth_at(pose.stamp_ns)
    return MapFrame(truth.compose(Pose2(p.x, p.y, p.yaw).inverse()))


def _amcl_errors(
    amcl: np.ndarray, truth: np.ndarray, frame: MapFrame
) -> tuple[np.ndarray, np.ndarray]:
    """Sim seconds and AMCL's position error (m) at each of its poses."""
    if len(amcl) == 0 or len(truth) == 0:
        return np.zeros(0), np.zeros(0)
    t = amcl[:, 0]
    errors = []
    for stamp, x, y, yaw in amcl:
        est = frame.to_world(Pose2(x, y, yaw))
        i = int(np.argmin(np.abs(truth[:, 0] - stamp)))
        errors.append(np.hypot(est.x - truth[i, 1], est.y - truth[i, 2]))
    return t / 1e9, np.array(errors)
