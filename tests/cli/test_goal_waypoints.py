"""mecanav.tools.goal's waypoints files: what loads, and what each fault says."""

from __future__ import annotations

import pytest

from mecanav.tools.goal import Waypoint, WaypointsError, load_waypoints


def test_waypoints_load_in_file_order_with_optional_tolerances(tmp_path):
    path = tmp_path / "route.toml"
    path.write_text(
        "[[waypoints]]\nx = 1\ny = -2.5\n\n"
        "[[waypoints]]\nx = 0.5\ny = 0\nyaw_deg = -90\nxy_tolerance_m = 0.1\n"
    )
    assert load_waypoints(path) == [
        Waypoint(x=1.0, y=-2.5),
        Waypoint(x=0.5, y=0.0, yaw_deg=-90.0, xy_tolerance_m=0.1),
    ]


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("", "missing required field `waypoints`"),
        ("waypoints = []\n", "at least one"),
        ("[[waypoints]]\nx = 1\ny = nan\n", "waypoint 1: expected finite"),
        ("[[waypoints]]\nx = 1\ny = 2\nz = 3\n", "unknown field `z`"),
        ("[[waypoints]]\nx = 1\ny = 2\nxy_tolerance_m = -1\n", ">= 0"),
        ("[[waypoints]\nx = 1\n", "line 1"),
        ("[[waypoints]]\nx = 1\ny = 'two'\n", "Expected `float`"),
    ],
)
def test_a_broken_waypoints_file_names_itself_and_the_fault(tmp_path, text, reason):
    path = tmp_path / "route.toml"
    path.write_text(text)
    with pytest.raises(WaypointsError, match="route.toml") as caught:
        load_waypoints(path)
    assert reason in str(caught.value)


def test_an_unreadable_waypoints_file_is_a_waypoints_error(tmp_path):
    with pytest.raises(WaypointsError, match="cannot read"):
        load_waypoints(tmp_path / "missing.toml")
    (tmp_path / "latin1.toml").write_bytes(b"x = '\xe9'\n")
    with pytest.raises(WaypointsError, match="cannot read"):
        load_waypoints(tmp_path / "latin1.toml")
