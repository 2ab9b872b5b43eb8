"""PlannerConfig carries the seed's move_base values (thesis §6.3, Appendix G)."""

import math

import msgspec
import pytest

from services.planner.config import PlannerConfig


def test_defaults_are_the_seed_values_with_our_goal_tolerances():
    cfg = PlannerConfig()
    assert cfg.costmap.obstacle_range_m == 2.5
    assert cfg.costmap.raytrace_range_m == 3.0
    assert cfg.costmap.inflation_radius_m == 0.55
    assert cfg.costmap.cost_scaling_factor == 10.0
    assert cfg.global_costmap.update_frequency_hz == 1.0
    assert cfg.local_costmap.resolution_m == 0.05
    assert cfg.global_planner.timeout_s == 5.0  # planner_patience
    assert cfg.recovery.escape_vel == -0.4
    assert cfg.controller.xy_goal_tolerance_m == 0.05
    assert cfg.controller.yaw_goal_tolerance_rad == pytest.approx(math.radians(3))
    # The window must hold everything the laser may mark.
    assert min(cfg.local_costmap.width_m, cfg.local_costmap.height_m) / 2 >= (
        cfg.costmap.obstacle_range_m
    )


def test_unknown_or_out_of_range_fields_fail_with_their_path():
    with pytest.raises(msgspec.ValidationError, match=r"\$\.costmap"):
        msgspec.convert({"costmap": {"obstacle_rnage_m": 2.0}}, PlannerConfig)
    with pytest.raises(msgspec.ValidationError, match="inflation_radius_m"):
        msgspec.convert({"costmap": {"inflation_radius_m": -1.0}}, PlannerConfig)


def test_config_decodes_from_toml_text():
    text = b"[controller]\nxy_goal_tolerance_m = 0.1\n"
    cfg = msgspec.toml.decode(text, type=PlannerConfig)
    assert cfg.controller.xy_goal_tolerance_m == 0.1
