"""The simulator half of ``mecanav bench amcl``: tracking, global, kidnap per world.

Each world of the plan (the lab, round its table; the office corridor loop,
the self-similar case) gets one stack (:class:`harness.amcl.simrun.SimRun`,
the world's true map file) that serves every trial in turn, so the figures
cost one start-up per world; the driver follows the world's loop
(``simrun.LOOPS``):

- tracking: ``initialpose`` 0.15 m / 0.1 m / 0.08 rad off the truth, then
  a ``tour_s`` tour round the loop; errors of every ``amcl/pose`` after
  the first converged one;
- global localization: ``global_trials`` times, wherever the tour has got
  to, ``amcl/global_localization`` and drive on until the first converged
  pose (success if within ``global_budget_m`` of travel and no converged
  pose of the trial is more than ``wrong_m`` off; the trial watches
  ``watch_m`` more after converging);
- kidnap: ``kidnap_trials`` times, ``sim/teleport`` to the far side of the
  loop (facing on), then travel until a converged pose within ``wrong_m``.

Poses are judged against ``sim/truth`` at their stamps; a scan's stamp
lags its measurement by up to ~70 ms (the sim integration test), worth
~2 cm at the tour's speed, which the figures include.
"""

from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harness.amcl.simrun import LOOPS, Drive, SimRun
from mecanav.benchmark import Progress

Loop = tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class SimPlan:
    """What the simulator bench drives and how it judges (the issue's thresholds).

    ``speed`` 1× (real time): at 2× on this shared 2-core machine (load
    average ~20 from other stacks) the drivers, fusion and AMCL fell
    seconds behind the simulated clock, base_driver reconnected and AMCL
    lost the robot (tracking mean 0.14 m, max 3.8 m); at real time the
    stack keeps up as it would on the robot.
    """

    worlds: tuple[str, ...] = ("lab", "office_loop")
    speed: float = 1.0
    tour_s: float = 180.0
    global_trials: int = 10
    global_budget_m: float = 10.0
    watch_m: float = 1.0
    wrong_m: float = 0.5
    kidnap_trials: int = 3
    kidnap_budget_m: float = 30.0
    settle_s: float = 0.5
    drive: Drive = Drive()


@dataclass(frozen=True, eq=False)
class SimFigures:
    """One world's tracking errors after convergence, per-trial travel (inf:
    failed), and what went wrong in the failed trials."""

    xy_m: np.ndarray
    yaw_rad: np.ndarray
    global_m: np.ndarray
    global_wrong: np.ndarray
    kidnap_m: np.ndarray
    wall_s: float
    hiccups: dict[str, int]
    failures: tuple[str, ...]


def tracking(
    run: SimRun, loop: Loop, plan: SimPlan, target: int
) -> tuple[np.ndarray, np.ndarray, int]:
    """The tour from a rough initial pose; errors from the first convergence on."""
    t = run.track.latest_truth()
    assert t is not None
    run.initial_pose(t[1] + 0.15, t[2] - 0.1, t[3] + 0.08, 0.25, 0.15)
    run.settle(plan.settle_s)
    since = run.now_ns()
    target = run.drive(
        loop, target, plan.drive.speed_m_s * plan.tour_s, drive=plan.drive
    )
    run.catch_up(run.now_ns())
    j = run.track.judged(since)
    ok = np.flatnonzero(j.converged)
    first = int(ok[0]) if ok.size else len(j.xy_m)
    return j.xy_m[first:], j.yaw_rad[first:], target


@dataclass(frozen=True)
class Trial:
    """A global or kidnap trial: travel until a correct convergence (inf: failed),
    whether a converged pose was ever wrong, the next waypoint, and the
    evidence (:meth:`SimRun.report`) when it failed."""

    travel_m: float
    wrong: bool
    target: int
    failure: str = ""


def global_trial(run: SimRun, loop: Loop, plan: SimPlan, target: int) -> Trial:
    """Travel until a correct convergence (inf if none), whether ever wrong."""
    run.catch_up(run.now_ns())
    start_m = run.track.travel_now()
    since = run.now_ns()
    run.global_localization()
    since += 300_000_000  # scans that began before the restart

    def converged() -> bool:
        return bool(run.track.judged(since).converged.any())

    target = run.drive(
        loop, target, plan.global_budget_m, until=converged, drive=plan.drive
    )
    if converged():
        target = run.drive(loop, target, plan.watch_m, drive=plan.drive)
    run.catch_up(run.now_ns())
    j = run.track.judged(since)
    flagged = j.converged
    wrong = bool((flagged & (j.xy_m > plan.wrong_m)).any())
    ok = np.flatnonzero(flagged & (j.xy_m <= plan.wrong_m))
    travel = float(j.travel_m[ok[0]] - start_m) if ok.size else math.inf
    if wrong or travel > plan.global_budget_m:
        return Trial(math.inf, wrong, target, run.report(since))
    return Trial(travel, wrong, target)


def kidnap_trial(run: SimRun, loop: Loop, plan: SimPlan, target: int) -> Trial:
    """Teleport to the loop's far side; travel until converged near the truth."""
    run.catch_up(run.now_ns())
    n = len(loop)
    far = (target + n // 2) % n
    after = (far + 1) % n
    (x, y), (nx, ny) = loop[far], loop[after]
    run.teleport(x, y, math.atan2(ny - y, nx - x))
    start_m = run.track.travel_now()
    since = run.now_ns() + 300_000_000

    def recovered() -> bool:
        j = run.track.judged(since)
        return bool((j.converged & (j.xy_m <= plan.wrong_m)).any())

    target = run.drive(
        loop, after, plan.kidnap_budget_m, until=recovered, drive=plan.drive
    )
    run.catch_up(run.now_ns())
    j = run.track.judged(since)
    ok = np.flatnonzero(j.converged & (j.xy_m <= plan.wrong_m))
    if not ok.size:
        return Trial(math.inf, False, target, run.report(since))
    return Trial(float(j.travel_m[ok[0]] - start_m), False, target)


def measure_world(world: str, progress: Progress, plan: SimPlan) -> SimFigures:
    """Every trial on one stack on ``world``, driving round ``LOOPS[world]``."""
    t0 = time.monotonic()
    loop = LOOPS[world]
    run_dir = Path(tempfile.mkdtemp(prefix=f"mecanav-amcl-bench-{world}-"))
    with SimRun(world=world, speed=plan.speed, run_dir=run_dir) as run:
        progress(
            f"amcl sim {world}: stack up at {plan.speed:g}x (logs in {run_dir}); "
            "tracking tour"
        )
        xy, yaw, target = tracking(run, loop, plan, 0)
        progress(
            f"amcl sim {world}: tracking mean {xy.mean():.3f} m, "
            f"max {xy.max():.3f} m over {xy.size} poses"
        )
        glob, wrong, failures = [], [], []
        for i in range(plan.global_trials):
            trial = global_trial(run, loop, plan, target)
            target = trial.target
            glob.append(trial.travel_m)
            wrong.append(trial.wrong)
            progress(
                f"amcl sim {world} global {i}: converged after "
                f"{trial.travel_m:.1f} m"
                + (" (confidently wrong)" if trial.wrong else "")
            )
            if trial.failure:
                failures.append(f"{world} global {i}:\n{trial.failure}")
        kid = []
        for i in range(plan.kidnap_trials):
            trial = kidnap_trial(run, loop, plan, target)
            target = trial.target
            kid.append(trial.travel_m)
            progress(
                f"amcl sim {world} kidnap {i}: recovered after {trial.travel_m:.1f} m"
            )
            if trial.failure:
                failures.append(f"{world} kidnap {i}:\n{trial.failure}")
        hits = list(run.track.collisions)
        hiccups = {**run.hiccups(), "collisions": len(hits)}
        if hits:
            progress(
                f"amcl sim {world}: the driver hit something at "
                + ", ".join(f"({x:.2f}, {y:.2f})" for x, y in hits[:5])
            )
        progress(
            f"amcl sim {world}: stack hiccups (sim behind its speed, base_driver "
            "reconnects, runs of scans without odometry, the driver's collisions): "
            + ", ".join(f"{k} {v}" for k, v in hiccups.items())
        )
    for failure in failures:
        progress(f"amcl sim: failed trial, {failure}")
    return SimFigures(
        xy_m=xy,
        yaw_rad=yaw,
        global_m=np.array(glob),
        global_wrong=np.array(wrong),
        kidnap_m=np.array(kid),
        wall_s=time.monotonic() - t0,
        hiccups=hiccups,
        failures=tuple(failures),
    )


def measure(progress: Progress, plan: SimPlan = SimPlan()) -> dict[str, SimFigures]:
    """Every world of the plan in turn, one stack at a time."""
    return {world: measure_world(world, progress, plan) for world in plan.worlds}
