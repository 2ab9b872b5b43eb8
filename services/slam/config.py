"""SlamConfig: the ``[slam]`` section, defaulted from the seed's hector_mapping setup.

Values named like hector's parameters keep the seed's Table 5.1 values
(thesis §5.1): ``map_resolution`` 0.05 m, ``map_size`` 2048 cells,
``map_start_x/y`` 0.5, ``laser_min_dist`` 0.4 m, ``laser_max_dist`` 7.5 m,
``update_factor_free`` 0.4, ``update_factor_occupied`` 0.7,
``map_update_distance_thresh`` 0.1 m, ``map_update_angle_thresh`` 0.025 rad and
``map_pub_period`` 2 s; unlike hector's, the map is not cut at the
``map_size`` canvas but grows to every cell the scans reach
(:mod:`services.slam.core.render`). The front-end, submap, loop-closure and
optimiser groups have no counterpart in the seed (hector has no back end);
their defaults are ours, chosen on the Intel and MIT CSAIL logs
(``bench.py``).
``deskew`` (ours, on): a live scan's beams are moved to the pose at its stamp
with the odometry over the revolution (:mod:`mecanav.deskew`); the logs'
scans carry no beam timing and are taken as they are.
``odometry_wait_s``, ``scan_retry_s`` and ``max_scan_lag_s`` (ours): a live
scan is matched with the odometry at its own stamp, never the newest one
held; it waits for that odometry (retried every ``scan_retry_s``) until a
scan ``odometry_wait_s`` newer has come, then goes on without odometry. A
scan that reaches the node more than ``max_scan_lag_s`` behind its clock is
dropped whole, and ``status/slam`` says "behind". ``files_dir`` (ours,
the working directory): the folder ``slam/save_map``, ``slam/serialize`` and
``slam/resume`` name their files in; a request's path is relative to it and
stays inside it (an absolute path or ``..`` is refused). These and
``map_pub_period``/``deskew`` are the node's: a saved session resumes under
other values of them.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from msgspec import Meta

from mecanav.settings import (
    NonNegative,
    OpenProbability,
    Positive,
    PositiveInt,
    Section,
    require_below,
)


class LaserMount(Section, frozen=True, kw_only=True):
    """Where the laser sits in ``base_link``: metres and radians."""

    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0


class FrontEndConfig(Section, frozen=True, kw_only=True):
    """Scan-to-submap matching: a small correlative search, then Gauss-Newton.

    The correlative search scores every pose on a grid of ``±window_m`` by
    ``±window_rad`` around the prediction; Gauss-Newton on the bilinearly
    interpolated probabilities then refines below a cell (hector's matcher,
    Kohlbrecher et al. 2011, §IV). ``translation_cost`` / ``rotation_cost``
    make the search prefer poses near the prediction (odometry, or constant
    velocity without it) when scores tie, and ``translation_weight`` /
    ``rotation_weight`` pull the refinement towards the prediction
    (Cartographer's Ceres matcher does the same) so a featureless corridor
    cannot slide. Without odometry the prediction is only a constant-velocity
    guess, so the ``*_without_odometry`` weights apply instead. The window
    widens with the predicted motion (``window_m_per_m``, ``window_rad_per_rad``):
    odometry is least trusted exactly when the robot moves or turns fast. It
    stops at ``window_max_m`` / ``window_max_rad`` so that an odometry jump
    (a reset, a resumed session in a new odometry frame) costs a bounded
    search instead of stalling the service; the Intel and MIT CSAIL logs never
    reach the bounds (their widest windows are 0.57 m and 47°).
    """

    correlative_search: bool = True
    window_m: NonNegative = 0.1
    window_rad: NonNegative = math.radians(4.0)
    window_m_per_m: NonNegative = 0.5
    window_rad_per_rad: NonNegative = 0.5
    window_max_m: Positive = 0.6
    window_max_rad: Positive = math.radians(50.0)
    angle_step_rad: Positive = math.radians(0.5)
    gauss_newton_iterations: PositiveInt = 8
    translation_cost: NonNegative = 2.0
    rotation_cost: NonNegative = 2.0
    translation_weight: NonNegative = 2.0
    rotation_weight: NonNegative = 2.0
    translation_weight_without_odometry: NonNegative = 0.2
    rotation_weight_without_odometry: NonNegative = 0.2
    max_points: PositiveInt = 400

    def __post_init__(self) -> None:
        require_below(self, "window_m", "window_max_m", or_equal=True)
        require_below(self, "window_rad", "window_max_rad", or_equal=True)


class SubmapConfig(Section, frozen=True, kw_only=True):
    """Local maps: every keyframe goes into two overlapping submaps."""

    keyframes_per_submap: Annotated[int, Meta(ge=2)] = 40
    margin_m: Positive = 6.0
    probability_min: OpenProbability = 0.12
    probability_max: OpenProbability = 0.97

    def __post_init__(self) -> None:
        require_below(self, "probability_min", "probability_max")


class LoopClosureConfig(Section, frozen=True, kw_only=True):
    """Branch-and-bound search of a keyframe against older, finished submaps.

    A keyframe is tried against submaps whose keyframes lie within
    ``search_radius_m`` of its current estimate. The window grows with the
    distance travelled since the submap was last extended (the drift the
    estimate can have gathered): ``window_min_m + window_m_per_m * d`` up to
    ``window_m``, and likewise in angle. A narrow window for recent submaps
    keeps a corridor from matching one door further along. Submaps last
    extended more than ``local_gap_keyframes`` keyframes ago (real loops) are
    tried before recent ones, nearest first, each at most once every
    ``retry_after_keyframes`` keyframes. A match is kept when the mean probability under
    its points is at least ``min_score``.
    """

    enabled: bool = True
    every_n_keyframes: PositiveInt = 3
    max_candidates: PositiveInt = 1
    search_radius_m: Positive = 5.0
    local_gap_keyframes: PositiveInt = 120
    retry_after_keyframes: PositiveInt = 9
    window_m: Positive = 1.5
    window_min_m: Positive = 0.15
    window_m_per_m: NonNegative = 0.05
    window_rad: Positive = math.radians(20.0)
    window_min_rad: Positive = math.radians(3.0)
    window_rad_per_m: NonNegative = math.radians(0.5)
    angle_step_rad: Positive = math.radians(0.75)
    max_range_m: Positive = 12.0
    min_score: OpenProbability = 0.62
    max_points: PositiveInt = 180
    cached_submaps: PositiveInt = 24

    def __post_init__(self) -> None:
        require_below(self, "window_min_m", "window_m", or_equal=True)
        require_below(self, "window_min_rad", "window_rad", or_equal=True)


class OdometryConfig(Section, frozen=True, kw_only=True):
    """How far the odometry is trusted, and when: :mod:`services.slam.core.delay`.

    With ``estimate_delay`` the odometry's delay against the scans is fitted
    from the turns over the last ``delay_window_scans`` scans (refitted
    every ``delay_fit_every_scans``) and the odometry is looked up that much
    later, once the fit has ``delay_min_samples`` samples and a standard
    error within ``delay_max_std_s``; never more than ``max_delay_s``
    either way. Steps whose heading disagrees by more than
    ``delay_max_residual_rad`` (a slip, a failed match) and chains broken by
    gaps over ``delay_max_gap_s`` are left out.

    With ``check_steps`` each step is judged: when the match around the
    odometry's prediction scores below ``doubt_score_ratio`` times the
    typical score (an average over recent scans, weight ``score_smoothing``)
    the scan is matched again around the scans' own constant-velocity
    guess, without the odometry's pull, and that match is taken if its mean
    probability is ``prefer_scans_by`` higher: odometry that froze, jumped
    or slipped for a step does not carry the map with it.
    """

    estimate_delay: bool = True
    max_delay_s: Positive = 0.5
    delay_window_scans: PositiveInt = 3000
    delay_fit_every_scans: PositiveInt = 100
    delay_min_samples: PositiveInt = 200
    delay_max_std_s: Positive = 0.01
    delay_max_residual_rad: Positive = math.radians(10.0)
    delay_max_gap_s: Positive = 2.0
    check_steps: bool = True
    doubt_score_ratio: Annotated[float, Meta(gt=0.0, le=1.0)] = 0.7
    prefer_scans_by: NonNegative = 0.05
    score_smoothing: OpenProbability = 0.05


class OptimizerConfig(Section, frozen=True, kw_only=True):
    """Pose graph: sigmas of each constraint kind and the robust kernel.

    The graph is solved every ``optimize_every_n_closures`` closures; closures
    still off by more than ``outlier_m`` / ``outlier_rad`` after a solve are
    switched off.
    """

    optimize_every_n_closures: PositiveInt = 10
    odometry_sigma_m: Positive = 0.02
    odometry_sigma_rad: Positive = 0.005
    submap_sigma_m: Positive = 0.02
    submap_sigma_rad: Positive = 0.005
    loop_sigma_m: Positive = 0.05
    loop_sigma_rad: Positive = 0.01
    robust_kernel: Literal["cauchy", "huber", "none"] = "huber"
    robust_kernel_scale: Positive = 3.0
    outlier_m: Positive = 0.3
    outlier_rad: Positive = 0.05
    max_iterations: PositiveInt = 30


class SlamConfig(Section, frozen=True, kw_only=True):
    """Everything the SLAM core and node read; see the module docstring."""

    map_resolution: Positive = 0.05
    map_size: PositiveInt = 2048
    map_start_x: Annotated[float, Meta(ge=0.0, le=1.0)] = 0.5
    map_start_y: Annotated[float, Meta(ge=0.0, le=1.0)] = 0.5
    map_pub_period: Positive = 2.0
    laser_min_dist: NonNegative = 0.4
    laser_max_dist: Positive = 7.5
    update_factor_free: OpenProbability = 0.4
    update_factor_occupied: OpenProbability = 0.7
    map_update_distance_thresh: NonNegative = 0.1
    map_update_angle_thresh: NonNegative = 0.025
    laser: LaserMount = LaserMount()
    deskew: bool = True
    odometry_wait_s: NonNegative = 0.5
    scan_retry_s: Positive = 0.05
    max_scan_lag_s: Positive = 0.5
    files_dir: str = "."
    front_end: FrontEndConfig = FrontEndConfig()
    odometry: OdometryConfig = OdometryConfig()
    submaps: SubmapConfig = SubmapConfig()
    loop_closure: LoopClosureConfig = LoopClosureConfig()
    optimizer: OptimizerConfig = OptimizerConfig()

    def __post_init__(self) -> None:
        require_below(self, "laser_min_dist", "laser_max_dist")
