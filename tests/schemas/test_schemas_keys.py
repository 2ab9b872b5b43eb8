"""Keys: one spelling per key, prefixed by the robot's name, checked names."""

from __future__ import annotations

import pytest

from schemas import KeyNameError, Keys, LaserScan, OccupancyGrid, TransformStamped


def test_every_key_starts_with_the_robot_name():
    keys = Keys("r2")
    for topic in keys.topics():
        assert topic.expr.startswith("r2/")
    for service in keys.services():
        assert service.expr.startswith("r2/")


def test_no_two_topics_share_a_key():
    exprs = [t.expr for t in Keys().topics()] + [s.expr for s in Keys().services()]
    assert len(exprs) == len(set(exprs))


def test_map_is_latched_and_scan_is_not():
    keys = Keys()
    assert keys.map.latched and keys.map.type is OccupancyGrid
    assert not keys.scan.latched and keys.scan.type is LaserScan


def test_resolve_accepts_short_and_full_names_and_tf():
    keys = Keys("robot")
    assert keys.resolve("scan") is not None
    assert keys.resolve("robot/odom/wheel").expr == "robot/odom/wheel"
    tf = keys.resolve("tf/odom/base_link")
    assert tf.expr == "robot/tf/odom/base_link" and tf.type is TransformStamped
    assert keys.resolve("tf_static/base_link/laser").latched


def test_resolve_of_an_unknown_name_lists_the_near_ones_else_the_known_ones():
    with pytest.raises(KeyNameError, match="did you mean scan\\?$"):
        Keys().resolve("skan")
    with pytest.raises(KeyNameError, match="known: .*scan.*status/<service>$"):
        Keys().resolve("foo/bar")


@pytest.mark.parametrize("bad", ["", "a/b", "robot*", "my robot", "x$y"])
def test_unsafe_robot_names_are_refused(bad):
    with pytest.raises(KeyNameError):
        Keys(bad)
