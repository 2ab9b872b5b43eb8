"""Cross-field config checks: a minimum above its maximum is refused at load,
with the file, the section and both values (``mecanav.settings``)."""

from __future__ import annotations

import pytest

from mecanav.config import ConfigError, MecanavConfig, load_config


@pytest.mark.parametrize(
    ("toml", "section", "says"),
    [
        (
            "[slam]\nlaser_min_dist = 8.0\n",
            "$.slam",
            "laser_min_dist (8) must be below laser_max_dist (7.5)",
        ),
        (
            "[slam.submaps]\nprobability_min = 0.98\n",
            "$.slam.submaps",
            "probability_min (0.98) must be below probability_max (0.97)",
        ),
        (
            "[slam.front_end]\nwindow_m = 1.0\n",
            "$.slam.front_end",
            "window_m (1) must be at most window_max_m (0.6)",
        ),
        (
            "[slam.loop_closure]\nwindow_min_m = 2.0\n",
            "$.slam.loop_closure",
            "window_min_m (2) must be at most window_m (1.5)",
        ),
        (
            "[amcl.filter]\nmin_particles = 3000\n",
            "$.amcl.filter",
            "min_particles (3000) must be at most max_particles (2000)",
        ),
        (
            "[amcl.map]\nfree_max = 70\n",
            "$.amcl.map",
            "free_max (70) must be below occupied_min (65)",
        ),
        (
            "[fusion.scan_odometry]\nmin_range_m = 9.0\n",
            "$.fusion.scan_odometry",
            "min_range_m (9) must be below max_range_m (8)",
        ),
        (
            "[lidar]\nrange_min_m = 5.0\nrange_max_m = 4.0\n",
            "$.lidar",
            "range_min_m (5) must be below range_max_m (4)",
        ),
        (
            "[lidar]\nmin_range_m = 5.0\nrange_max_m = 4.0\n",
            "$.lidar",
            "min_range_m (5) must be below range_max_m (4)",
        ),
        (
            "[planner.costmap]\nobstacle_range_m = 4.0\n",
            "$.planner.costmap",
            "obstacle_range_m (4) must be at most raytrace_range_m (3)",
        ),
        (
            "[sim.lidar]\nmin_range_m = 9.0\n",
            "$.sim.lidar",
            "min_range_m (9) must be below max_range_m (8)",
        ),
        (
            "[[sim.slip.patches]]\nx_min = 1.0\nx_max = 0.0\ny_min = 0.0\n"
            "y_max = 1.0\n",
            "$.sim.slip.patches[0]",
            "x_min (1) must be below x_max (0)",
        ),
    ],
)
def test_a_minimum_above_its_maximum_is_refused_with_the_section(
    tmp_path, toml, section, says
):
    path = tmp_path / "robot.toml"
    path.write_text(toml)
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert str(err.value) == f"{path}: {says} - at `{section}`"


@pytest.mark.parametrize(
    "toml",
    [
        "[amcl.filter]\nmin_particles = 2000\nmax_particles = 2000\n",
        "[slam.front_end]\nwindow_m = 0.6\n",
        '[lidar]\nrange_min_m = 5.0\nrange_max_m = "model"\n',
    ],
)
def test_equal_bounds_where_they_may_be_and_model_limits_pass(tmp_path, toml):
    path = tmp_path / "robot.toml"
    path.write_text(toml)
    load_config(path)


def test_the_defaults_pass_their_own_checks():
    MecanavConfig()
