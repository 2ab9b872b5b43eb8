"""AMCL's configuration: the seed's amcl parameters (thesis Table 6.1, Appendix F).

Field names follow ROS amcl's parameters without their ``odom_`` / ``laser_``
prefixes, grouped by concern. Values the seed did not set keep ROS amcl's
defaults; values the seed could not express (global localization budget,
convergence guard) are ours and say so.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from msgspec import Meta

from mecanav.settings import (
    NonNegative,
    Positive,
    PositiveInt,
    Probability,
    Section,
    require_below,
)


class OdomConfig(Section, frozen=True, kw_only=True):
    """Motion model (Table 6.1: ``odom_model omni``, alphas 0.25/0.25/0.25/0.25/0.1).

    ``alpha1`` rotation noise from rotation, ``alpha2`` rotation from
    translation, ``alpha3`` translation from translation, ``alpha4``
    translation from rotation, ``alpha5`` strafe from translation (omni only).
    """

    model: Literal["omni", "omni_corrected", "diff"] = "omni"
    alpha1: NonNegative = 0.25
    alpha2: NonNegative = 0.25
    alpha3: NonNegative = 0.25
    alpha4: NonNegative = 0.25
    alpha5: NonNegative = 0.1


class LaserConfig(Section, frozen=True, kw_only=True):
    """Sensor model (Table 6.1: ``likelihood_field``, 60 beams, z_hit 0.5, ...).

    ``combine`` is ours: how per-beam likelihoods make a particle's weight.
    ``log_sum`` multiplies them (Probabilistic Robotics; Nav2's
    ``likelihood_field_prob``); ``cubes`` is amcl's ``1 + Σ pz³``, kept for
    comparison with the seed, which tracks about three times worse here.
    ``tempering`` (ours, ``log_sum`` only) raises the product to this power:
    neighbouring beams share map errors, so 60 beams are not 60 independent
    measurements, and the untempered product kills the right hypothesis in
    look-alike places (a synthetic corridor: 4 of 10 global runs confidently
    wrong at 1.0, 1 of 10 at 0.3, for a lab tracking error of 1.8 → 2.3 cm).

    ``sigma_hit`` 0.1 m, not the seed's 0.2, with ``tempering`` 0.5 (was
    0.3): the office corridor loop looks alike turned by 180° but for its
    pillars (0.3 m offset) and a 0.25 m printer alcove, which 60 beams hit
    with one to four beams; at 0.2 m the field scored the true pose and its
    turned twin within 1 nat per scan. Global localization from no pose on
    that map's ray-cast scans, 20 starts round the loop: 0.2 m / 0.3 found
    the robot within 10 m in 14, 3 confidently wrong; 0.1 m / 0.3 in 16, 1
    wrong; 0.1 m / 0.5 with three replays in 19, none wrong (lab: 20 of 20).
    On the real stack 0.2 m / 0.3 reported a wrong pose in 1 of 5 global
    trials and lost the robot to the twin once in the tracking tour.
    """

    model: Literal["likelihood_field", "beam"] = "likelihood_field"
    combine: Literal["log_sum", "cubes"] = "log_sum"
    tempering: Annotated[float, Meta(gt=0.0, le=1.0)] = 0.5
    max_beams: Annotated[int, Meta(ge=2)] = 60
    z_hit: NonNegative = 0.5
    z_short: NonNegative = 0.05
    z_max: NonNegative = 0.05
    z_rand: NonNegative = 0.5
    sigma_hit: Positive = 0.1
    lambda_short: Positive = 0.1
    likelihood_max_dist: Positive = 2.0


class FilterConfig(Section, frozen=True, kw_only=True):
    """Particle budget, KLD sampling, resampling, recovery and update gating.

    ``kld_bin_xy_m`` / ``kld_bin_yaw_rad`` are amcl's fixed histogram cells
    (0.5 m, 10°), used for both KLD sampling and clustering.
    ``global_particles`` is ours: amcl spreads ``max_particles`` for global
    localization, too few to find the robot reliably in a room; the larger
    budget holds until the filter first converges, then ``max_particles`` caps.
    ``global_random_fraction`` (ours) keeps injecting that share of random
    particles until then, so that a look-alike place that won the first scans
    keeps meeting challengers (a corridor seen from either end).
    ``search_effective_fraction`` (ours): during a global search the
    likelihood is tempered further, as far as needed for the weights to keep
    this share of the particles effective (``1/Σw²``), so that places which
    fit alike all keep particles instead of the luckiest draw taking all.
    ``rest_update_scans`` (ours; 0 = off): while not converged and at rest
    (below the update gating), every so many scans update the filter anyway,
    the particles jittered by ``rest_jitter_m`` / ``rest_jitter_rad`` (σ)
    so the repeated view does not collapse the set: a robot given its pose
    converges without driving, and a wrong pose is noticed standing still.
    ``lost_random_fraction`` (ours): when augmented MCL asks for more than
    this share of random particles while the convergence guard fails, the
    filter counts as lost and searches globally again (budget, challengers,
    replay check), as after a kidnap.
    """

    min_particles: PositiveInt = 500
    max_particles: PositiveInt = 2000
    global_particles: PositiveInt = 20_000
    search_min_particles: PositiveInt = 5_000
    kld_err: Positive = 0.05
    kld_z: Positive = 0.99
    kld_bin_xy_m: Positive = 0.5
    kld_bin_yaw_rad: Positive = math.radians(10.0)
    global_random_fraction: Probability = 0.05
    search_effective_fraction: Probability = 0.1
    lost_random_fraction: Probability = 0.1
    resample_interval: PositiveInt = 1
    recovery_alpha_slow: Probability = 0.001
    recovery_alpha_fast: Probability = 0.1
    update_min_d: NonNegative = 0.2
    update_min_a: NonNegative = 0.2
    rest_update_scans: Annotated[int, Meta(ge=0)] = 3
    rest_jitter_m: NonNegative = 0.02
    rest_jitter_rad: NonNegative = math.radians(1.0)

    def __post_init__(self) -> None:
        require_below(self, "min_particles", "max_particles", or_equal=True)


class ConvergenceConfig(Section, frozen=True, kw_only=True):
    """When the filter may say "converged" (ours; amcl has no such guard).

    All must hold for ``min_updates`` filter updates in a row: the best
    cluster carries at least ``min_cluster_weight`` of the weight, its
    position spread (largest standard deviation) is at most ``max_xy_std_m``
    and its yaw spread at most ``max_yaw_std_rad``, and the map explains at
    least ``min_hit_fraction`` of the scan's returns cast from the estimate
    (a return ending within ``hit_dist_m`` of a mapped obstacle, or short of
    one, as at an unmapped chair; not one that passed through a wall). The
    fit test is what keeps a tight cluster in the wrong place from being
    reported as converged; it is also checked on every scan between filter
    updates, from the estimate carried forward by odometry, so a kidnap
    clears the flag at once. On the synthetic lab a correct estimate fits
    ≥ 96 % of returns, with six unmapped chairs about 90 % of scans pass.

    ``replays``: before "converged" after a global search, that many
    independent global searches replay the last ``replay_updates`` stored
    updates; where one ends farther than ``replay_agree_m`` /
    ``replay_agree_rad`` from the estimate is a candidate rival (0 turns
    them off). Look-alike places fool one search far more often than three
    independent ones: in the synthetic corridor 1 of 20 global runs was
    confidently wrong with one replay (judged by place), none with two; in
    the office loop's twin halves three (see ``LaserConfig``).

    ``rivals``: the best other place is also searched for directly, and
    every candidate is scored on the stored scans
    (:mod:`services.amcl.core.rivals`); unless the estimate explains them
    better by ``rival_margin`` (tempered log-likelihood, nats) the state is
    "ambiguous" and particles are put at the rival so both compete. Without
    ``rivals`` a replay that ends elsewhere refuses by its place alone. 30
    stored updates (about 6 m), not 15: over 3 m of a large open hall a
    wrong place could explain the scans as well. A symmetric room's twin
    scores within 1 nat; the synthetic lab's best rival 64-163 nats worse,
    the look-alike corridor's 9-90 (with 15 updates).

    ``reseed_updates`` (0 = off): every so many updates of a search that
    has not converged, the same search puts particles where
    the stored scans fit better than at its best cluster (sensor
    resetting): in a large map the uniform set is too sparse to hold a
    particle near the robot.

    ``hypothesis_weight``: a cluster holding at least this share of the
    weight is a hypothesis, published with the estimate; two or more, or a
    replay that ended elsewhere, make the state "ambiguous". A tracked pose
    (given by ``initialpose``, or converged) is "lost" when the median fit
    of its last ``lost_updates`` updates (about a metre of travel at the
    update gating) is below ``lost_hit_fraction``: the scans contradict it,
    and a global search starts by itself. Unmapped clutter lowers a right
    pose's fit to 0.8-0.9, not to one half.
    """

    min_cluster_weight: Probability = 0.9
    max_xy_std_m: Positive = 0.15
    max_yaw_std_rad: Positive = math.radians(8.0)
    hit_dist_m: Positive = 0.1
    min_hit_fraction: Probability = 0.9
    min_updates: PositiveInt = 3
    replays: Annotated[int, Meta(ge=0)] = 3
    replay_updates: PositiveInt = 30
    replay_agree_m: Positive = 0.5
    replay_agree_rad: Positive = math.radians(20.0)
    rivals: bool = True
    rival_margin: Positive = 10.0
    reseed_updates: Annotated[int, Meta(ge=0)] = 5
    hypothesis_weight: Probability = 0.1
    lost_hit_fraction: Probability = 0.5
    lost_updates: PositiveInt = 5


class MapConfig(Section, frozen=True, kw_only=True):
    """How occupancy values (0..100, -1 unknown) split into free / occupied.

    Same thresholds as the seed's map.yaml (occupied 0.65, free 0.196).
    ``unknown_walls`` (ours): the unknown cells beside free space count as
    walls for the likelihood field — ``auto`` when most of them are unknown
    (a greyscale map whose walls fall between its thresholds, as Willow
    Garage's 2010 map: 97 %), ``yes`` always, ``no`` never (amcl's way).
    """

    occupied_min: Annotated[int, Meta(ge=0, le=100)] = 65
    free_max: Annotated[int, Meta(ge=0, le=100)] = 19
    unknown_walls: Literal["auto", "yes", "no"] = "auto"

    def __post_init__(self) -> None:
        require_below(self, "free_max", "occupied_min")


class InitialPose(Section, frozen=True, kw_only=True):
    """A starting pose in the map frame and its standard deviations (amcl's)."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    std_x_m: NonNegative = 0.5
    std_y_m: NonNegative = 0.5
    std_yaw_rad: NonNegative = math.pi / 12.0


class AmclConfig(Section, frozen=True, kw_only=True):
    """The ``[amcl]`` section of the robot's TOML file.

    The map comes from ``map_path`` when set (a ROS map_server YAML naming a
    PGM or PNG, as our SLAM or ``map_saver`` writes it; the YAML's negate,
    thresholds and mode apply) and is then republished on the latched ``map``
    key unless ``publish_map`` is off; without ``map_path`` it comes from the
    ``map`` key. A map file that cannot be read stops the node at start.

    ``scan_wait_s`` (ours; amcl's tf message filter): a scan newer than the
    odometry waits for it until a scan this much newer has come, then it is
    dropped; waiting scans are retried every ``scan_retry_s``.
    ``max_lag_s`` (ours): a scan updated more than this after its stamp (by
    the node's clock) makes ``status/amcl`` say "behind" (warn) with a
    logged warning: on a starved machine the pose is then that old.
    ``deskew`` (ours, on): each beam is moved to the pose at the middle of the
    revolution with the odometry across it (:mod:`mecanav.deskew`).

    The filter starts by global localization unless ``use_initial_pose``:
    the seed had to give amcl its pose by hand; here that is optional.
    ``published_particles`` caps the particles sent on ``amcl/particles``
    (for display); ``random_seed`` makes a run repeatable.
    ``transform_tolerance_s`` (Table 6.1: 1.25) post-dates the published
    map→odom transform, as amcl does.
    """

    map_path: str = ""
    publish_map: bool = True
    scan_wait_s: NonNegative = 1.0
    deskew: bool = True
    scan_retry_s: Positive = 0.05
    max_lag_s: Positive = 0.5
    base_frame_id: str = "base_link"
    odom_frame_id: str = "odom"
    global_frame_id: str = "map"
    transform_tolerance_s: NonNegative = 1.25
    use_initial_pose: bool = False
    initial_pose: InitialPose = InitialPose()
    published_particles: Annotated[int, Meta(ge=0)] = 500
    random_seed: Annotated[int, Meta(ge=0)] = 0
    odom: OdomConfig = OdomConfig()
    laser: LaserConfig = LaserConfig()
    filter: FilterConfig = FilterConfig()
    convergence: ConvergenceConfig = ConvergenceConfig()
    map: MapConfig = MapConfig()
