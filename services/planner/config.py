"""The planner's configuration: the seed's move_base values (thesis §6.3, Appendix G).

Defaults come from the seed's ``costmap_common_params.yaml``,
``global_costmap_params.yaml``, ``local_costmap_params.yaml`` and
``base_local_planner_params.yaml``. Where we differ on purpose the field says why:
goal tolerances are 5 cm and 3° (the seed ended goals up to ~50° off), the
controller runs at 20 Hz (the seed's ``controller_frequency`` of 1 Hz is far too
slow for a 0.7 m/s base), and the local window is 7 × 7 m (the seed's 20 × 10 m
is larger than the 3 m ``raytrace_range`` it can ever fill). The seed's
``min_vel_x/y`` 0.3 m/s and ``min_in_place_vel_theta`` 0.5 rad/s are not kept: a
base that cannot go slower than 0.3 m/s cannot stop within 5 cm. Velocity and
acceleration limits and the footprint live in the shared ``RobotDescription``.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from msgspec import Meta

from mecanav.settings import NonNegative, Positive, PositiveInt, Section, require_below


class CostmapConfig(Section, frozen=True, kw_only=True):
    """Layers shared by the global and local costmaps (``costmap_common_params``)."""

    obstacle_range_m: Positive = 2.5
    # Beyond the raytrace range a marked obstacle could never be cleared.
    raytrace_range_m: Positive = 3.0
    inflation_radius_m: Positive = 0.55
    cost_scaling_factor: NonNegative = 10.0
    # costmap_2d's default: the grid cannot resolve contact finer than this.
    footprint_padding_m: NonNegative = 0.01
    # map_server's occupied_thresh 0.65: map cells at or above this are lethal.
    occupied_threshold: Annotated[int, Meta(ge=1, le=100)] = 65

    def __post_init__(self) -> None:
        require_below(self, "obstacle_range_m", "raytrace_range_m", or_equal=True)


class GlobalCostmapConfig(Section, frozen=True, kw_only=True):
    """The map-sized costmap (``global_costmap_params``)."""

    update_frequency_hz: Positive = 1.0
    # Unknown map cells stay unknown (costmap_2d track_unknown_space).
    track_unknown_space: bool = True


class LocalCostmapConfig(Section, frozen=True, kw_only=True):
    """The rolling window around the robot (``local_costmap_params``); it is
    updated with every scan."""

    width_m: Positive = 7.0
    height_m: Positive = 7.0
    resolution_m: Positive = 0.05
    # Cells no beam has seen count as free in the window.
    track_unknown_space: bool = False
    publish_frequency_hz: Positive = 1.0


class GlobalPlannerConfig(Section, frozen=True, kw_only=True):
    """Search over the global costmap's cost and the replanning policy."""

    # Both are exact on the graph they search. Measured (bench.py, office maps):
    # inside the coarse corridor plain Dijkstra is faster than A*, whose
    # reduced weights and f-bound rounds cost more than they prune there.
    algorithm: Literal["astar", "dijkstra"] = "dijkstra"
    # Traversal cost of a step = length · (1 + cost_weight · cost / 252).
    cost_weight: NonNegative = 3.0
    allow_unknown: bool = False
    # Grids above this many cells are searched coarse-to-fine.
    hierarchical_min_cells: PositiveInt = 40_000
    coarse_factor: Annotated[int, Meta(ge=2, le=32)] = 8
    corridor_radius_cells: PositiveInt = 1
    smooth: bool = True
    # Seed planner_patience 5 s: give up planning after this long.
    timeout_s: Positive = 5.0
    replan_frequency_hz: Positive = 1.0
    # A start inside the inscribed band (a mark within the footprint's
    # inscribed radius) is planned from: inscribed cells within this distance
    # of it count as passable (lethal ones never do).
    start_band_m: NonNegative = 0.25
    # A replan replaces the plan being followed only when it is this much
    # cheaper (a fraction of the current plan's remaining cost).
    keep_plan_margin: Annotated[float, Meta(ge=0.0, lt=1.0)] = 0.1


class ControllerConfig(Section, frozen=True, kw_only=True):
    """The sampling local controller (replaces TrajectoryPlannerROS)."""

    frequency_hz: Positive = 20.0
    sim_time_s: Positive = 1.5
    # One rollout pose per control period: at 0.7 m/s, coarser steps let a
    # footprint corner clip a door jamb between two checked poses.
    sim_steps: PositiveInt = 30
    vx_samples: PositiveInt = 9
    vy_samples: PositiveInt = 9
    wz_samples: PositiveInt = 9
    path_distance_bias: NonNegative = 1.0
    goal_distance_bias: NonNegative = 1.5
    occdist_scale: NonNegative = 0.3
    heading_bias: NonNegative = 0.3
    lookahead_m: Positive = 1.0
    # Within this distance of the goal the heading term aims at the goal yaw.
    heading_blend_m: Positive = 1.0
    # Within this distance the controller drives straight at the goal.
    final_approach_m: Positive = 0.3
    # Near the goal speed ≤ gain · error (1/s), so one lagging period cannot
    # overshoot: gain · period stays well below 1.
    approach_gain_per_s: Positive = 5.0
    xy_goal_tolerance_m: Positive = 0.05
    yaw_goal_tolerance_rad: Positive = math.radians(3.0)
    latch_xy_goal_tolerance: bool = True
    # Inside the xy tolerance the robot latches (only rotates) once it moves
    # slower than this (m/s); it has arrived when it also turns slower (rad/s).
    stopped_speed: Positive = 0.01


class RecoveryConfig(Section, frozen=True, kw_only=True):
    """What the navigator does when the controller is stuck."""

    escape_vel: Annotated[float, Meta(le=0.0)] = -0.4
    escape_distance_m: Positive = 0.3
    max_retries: Annotated[int, Meta(ge=0)] = 3
    # No progress of this much within the patience counts as stuck.
    progress_m: Positive = 0.05
    controller_patience_s: Positive = 2.0
    # A longer gap between ticks means the node held the base (no pose from
    # the localizer, a starved machine): the progress clock restarts after it.
    tick_gap_s: Positive = 0.25


class SafetyConfig(Section, frozen=True, kw_only=True):
    """The collision monitor on the raw scan (independent of the costmaps)."""

    enabled: bool = True
    # Zones: the footprint grown by these margins on every side. The
    # controller keeps the stop zone clear (node.py), so it must stay small:
    # with 5 cm a square base could not turn to its goal heading 0.35 m from
    # a chair leg. Measured on the stack (bench missions): a 0.3 m slowdown
    # zone at 0.4 had the robot crawl through the lab's and flat's 0.9 m gaps.
    stop_margin_m: NonNegative = 0.02
    slowdown_margin_m: NonNegative = 0.2
    slowdown_ratio: Annotated[float, Meta(ge=0.0, le=1.0)] = 0.5
    # The command is held this long to see whether it closes in on a point.
    horizon_s: Positive = 0.5
    horizon_steps: PositiveInt = 5


class LocalizationGateConfig(Section, frozen=True, kw_only=True):
    """When the planner acts on the robot's pose (ours; move_base trusts any
    tf). With ``required``, goals start and succeed only while the newest
    ``localization`` message, at most ``max_age_s`` old, says converged;
    "lost" or "ambiguous" end a running goal (``NotLocalized``), anything
    else holds the robot still for up to ``grace_s``. Off only where no
    localizer runs and map→odom is fixed (a bench on a perfect model)."""

    required: bool = True
    max_age_s: Positive = 2.0
    grace_s: Positive = 3.0


class PlannerConfig(Section, frozen=True, kw_only=True):
    """Everything the planner service reads from the ``[planner]`` TOML section."""

    costmap: CostmapConfig = CostmapConfig()
    global_costmap: GlobalCostmapConfig = GlobalCostmapConfig()
    local_costmap: LocalCostmapConfig = LocalCostmapConfig()
    global_planner: GlobalPlannerConfig = GlobalPlannerConfig()
    controller: ControllerConfig = ControllerConfig()
    recovery: RecoveryConfig = RecoveryConfig()
    safety: SafetyConfig = SafetyConfig()
    localization: LocalizationGateConfig = LocalizationGateConfig()
    # Seed global_frame /map and robot_base_frame /base_link.
    global_frame: str = "map"
    odom_frame: str = "odom"
    robot_base_frame: str = "base_link"
    # How stale the robot's pose may be before the planner stops the base.
    transform_tolerance_s: Positive = 0.3
    # Scans are de-skewed to the middle of their revolution with the odometry
    # across it (mecanav.deskew) before the costmaps and the monitor see them.
    deskew: bool = True
    # Display copies of costmaps are downsampled by this factor.
    display_downsample: PositiveInt = 4
    status_frequency_hz: Positive = 1.0
