"""Is there another place that explains the recent scans as well? (the rival check)

A particle filter that searched the whole map ends on one place even when
two fit alike: of a symmetric room's two halves, the one whose random
particles happened to lie closest takes all the weight within two or three
updates, and an independent search does the same by the same luck. So
before a global search may say "converged", the best other place is looked
for directly: candidates are the poses of a fresh uniform draw that fit the
newest scans best, each is refined by local search, and every candidate and
the estimate are scored by how well they explain the whole stored history
(each stored scan at the candidate moved back by the odometry); the draws
are screened on the newest few updates, not one, as one view from a large
open floor fits many places. A rival
scoring within a margin of the estimate makes the state ambiguous.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from mecanav.se2 import Pose2, compose, wrap_angle

from .cluster import bin_indices, bin_keys
from .gridmap import LocalizationMap
from .scan import SelectedBeams

# Local search: (xy σ m, yaw σ rad) per round, coarse to fine.
REFINE_STEPS = (
    (0.2, 0.1),
    (0.1, 0.05),
    (0.1, 0.05),
    (0.04, 0.02),
    (0.04, 0.02),
    (0.015, 0.008),
)
REFINE_DRAWS = 24
CANDIDATES_KEPT = 300
SCREENING_UPDATES = 3  # the newest updates that screen the uniform draws
MAX_SEEDS = 16


class Sensor(Protocol):
    def log_likelihood(
        self, particles: np.ndarray, beams: SelectedBeams
    ) -> np.ndarray: ...


class Scored(Protocol):
    @property
    def odom(self) -> Pose2: ...
    @property
    def beams(self) -> SelectedBeams: ...


@dataclass(frozen=True, eq=False)
class Rival:
    """The best place away from the estimate, at the newest update's time.

    ``margin`` is its history score minus the estimate's (tempered nats):
    near 0 or above, the scans cannot tell the two apart.
    """

    pose: Pose2
    margin: float


def history_score(
    grid: LocalizationMap,
    sensor: Sensor,
    history: Sequence[Scored],
    poses: np.ndarray,
    temper: Callable[[np.ndarray], np.ndarray],
) -> np.ndarray:
    """Σ over the stored updates of each pose's tempered log-likelihood (N,).

    ``poses`` (N×3) are at the newest update; each older scan is scored at
    the pose the odometry puts the robot at then. A pose off free space
    scores −∞.
    """
    back = history[-1].odom.inverse()
    total = np.zeros(len(poses))
    for entry in history:
        at = compose(poses, back.compose(entry.odom).as_array())
        loglik = temper(sensor.log_likelihood(at, entry.beams))
        total += np.where(grid.is_free(at[:, 0], at[:, 1]), loglik, -np.inf)
    return total


def best_rival(
    grid: LocalizationMap,
    sensor: Sensor,
    history: Sequence[Scored],
    estimate: Pose2,
    rng: np.random.Generator,
    *,
    temper: Callable[[np.ndarray], np.ndarray],
    candidates: int,
    apart_m: float,
    apart_rad: float,
    bin_xy_m: float,
    bin_yaw_rad: float,
    screen: Sensor,
    also: Sequence[Pose2] = (),
) -> Rival | None:
    """The best-scoring place at least ``apart_m`` or ``apart_rad`` from
    ``estimate``, or None when no candidate is that far (a map with one
    place to be). ``screen``: a smoother model of the same scans for the
    draws (a draw a quarter metre off the robot must still stand out);
    ``also``: more candidates (where other searches ended)."""
    draws = grid.sample_free(candidates, rng)
    fit = history_score(grid, screen, history[-SCREENING_UPDATES:], draws, temper)
    top = draws[np.argsort(-fit)[:CANDIDATES_KEPT]]
    # The best of each histogram cell group is a seed: one per place.
    keys = bin_keys(bin_indices(top, bin_xy_m, bin_yaw_rad))
    _, first = np.unique(keys, return_index=True)
    seeds = top[np.sort(first)[:MAX_SEEDS]]
    extra = np.array([p.as_array() for p in also]).reshape(-1, 3)
    seeds = np.vstack([estimate.as_array(), seeds, extra])

    def score(poses: np.ndarray) -> np.ndarray:
        return history_score(grid, sensor, history, poses, temper)

    best, best_score = _refine(score, seeds, rng)
    d_xy = np.hypot(best[:, 0] - best[0, 0], best[:, 1] - best[0, 1])
    d_yaw = np.abs(wrap_angle(best[:, 2] - best[0, 2]))
    away = np.flatnonzero((d_xy > apart_m) | (d_yaw > apart_rad))
    if away.size == 0 or not np.isfinite(best_score[0]):
        return None
    k = int(away[np.argmax(best_score[away])])
    return Rival(
        pose=Pose2.from_array(best[k]), margin=float(best_score[k] - best_score[0])
    )


def _refine(
    score: Callable[[np.ndarray], np.ndarray],
    seeds: np.ndarray,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """Random local search from each seed: keep the best of ``REFINE_DRAWS``
    perturbations per round, if better."""
    best = seeds.copy()
    best_score = score(best)
    rows = np.arange(len(best))
    for xy, yaw in REFINE_STEPS:
        spread = np.array([xy, xy, yaw])
        trial = (
            best[:, None, :]
            + rng.normal(0.0, 1.0, (len(best), REFINE_DRAWS, 3)) * spread
        )
        trial[..., 2] = wrap_angle(trial[..., 2])
        got = score(trial.reshape(-1, 3)).reshape(len(best), REFINE_DRAWS)
        pick = got.argmax(axis=1)
        better = got[rows, pick] > best_score
        best[better] = trial[rows[better], pick[better]]
        best_score[better] = got[rows[better], pick[better]]
    return best, best_score
