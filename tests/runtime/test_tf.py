"""The transform buffer: chains, interpolation, and refusing to extrapolate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanav.geometry import Transform, quat_rotate
from mecanav.runtime import (
    ExtrapolationError,
    NotConnected,
    TransformBuffer,
    UnknownFrame,
)
from schemas import Quaternion, TransformStamped, Vector3

S = 1_000_000_000


def tf(parent, child, stamp_ns, x=0.0, y=0.0, z=0.0, yaw=0.0):
    return TransformStamped(
        stamp_ns=stamp_ns,
        frame_id=parent,
        child_frame_id=child,
        translation=Vector3(x=x, y=y, z=z),
        rotation=Quaternion.from_yaw(yaw),
    )


def test_lookup_interpolates_translation_and_yaw_halfway():
    buffer = TransformBuffer()
    buffer.add(tf("odom", "base_link", 1 * S, x=0.0, yaw=0.0))
    buffer.add(tf("odom", "base_link", 2 * S, x=1.0, yaw=math.pi / 2))
    mid = buffer.lookup("odom", "base_link", int(1.5 * S))
    np.testing.assert_allclose(mid.translation, [0.5, 0.0, 0.0])
    assert mid.yaw == pytest.approx(math.pi / 4)


def test_lookup_chains_through_the_tree_and_inverts():
    buffer = TransformBuffer()
    buffer.add(tf("map", "odom", 0, x=1.0, yaw=math.pi / 2))
    buffer.add(tf("odom", "base_link", 0, x=2.0))
    buffer.add(
        tf("base_link", "laser", 0, x=-0.1, z=0.2, yaw=-math.pi / 2), static=True
    )
    laser_in_map = buffer.lookup("map", "laser", 0)
    # base_link at (1, 2) facing +y; the laser sits 0.1 m behind it: (1, 1.9).
    np.testing.assert_allclose(laser_in_map.translation, [1.0, 1.9, 0.2], atol=1e-12)
    assert laser_in_map.yaw == pytest.approx(0.0, abs=1e-12)
    map_in_laser = buffer.lookup("laser", "map", 0)
    identity = map_in_laser @ laser_in_map
    np.testing.assert_allclose(identity.translation, 0.0, atol=1e-12)


def test_static_transforms_answer_at_any_time():
    buffer = TransformBuffer()
    buffer.add(tf("base_link", "imu", 0, z=0.2), static=True)
    assert buffer.lookup("base_link", "imu", 10**12).translation[2] == pytest.approx(
        0.2
    )


def test_lookup_beyond_the_tolerance_is_refused():
    buffer = TransformBuffer(tolerance_s=0.1)
    buffer.add(tf("odom", "base_link", 1 * S))
    buffer.add(tf("odom", "base_link", 2 * S, x=1.0))
    assert buffer.lookup("odom", "base_link", int(2.05 * S)).translation[0] == 1.0
    with pytest.raises(ExtrapolationError, match="after the newest"):
        buffer.lookup("odom", "base_link", int(2.5 * S))
    with pytest.raises(ExtrapolationError, match="before the oldest"):
        buffer.lookup("odom", "base_link", int(0.5 * S))


def test_unknown_and_disconnected_frames_have_their_own_errors():
    buffer = TransformBuffer()
    buffer.add(tf("odom", "base_link", 0))
    buffer.add(tf("world", "other", 0))
    with pytest.raises(UnknownFrame, match="'nowhere'"):
        buffer.lookup("odom", "nowhere", 0)
    with pytest.raises(NotConnected, match="no chain"):
        buffer.lookup("odom", "other", 0)


def test_history_older_than_the_cache_is_forgotten():
    buffer = TransformBuffer(cache_s=1.0, tolerance_s=0.0)
    for i in range(30):
        buffer.add(tf("odom", "base_link", i * S // 10, x=float(i)))
    with pytest.raises(ExtrapolationError):
        buffer.lookup("odom", "base_link", 0)
    assert buffer.lookup("odom", "base_link", 29 * S // 10).translation[0] == 29.0


def test_out_of_order_transforms_are_kept_in_time_order():
    buffer = TransformBuffer()
    buffer.add(tf("odom", "base_link", 2 * S, x=2.0))
    buffer.add(tf("odom", "base_link", 1 * S, x=1.0))
    assert buffer.lookup("odom", "base_link", int(1.5 * S)).translation[0] == 1.5


def test_transform_composition_matches_planar_closed_form():
    a = Transform.planar(1.0, 0.0, math.pi / 2)
    b = Transform.planar(1.0, 0.0, 0.0)
    c = a @ b
    np.testing.assert_allclose(c.translation, [1.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(c.apply(np.array([[1.0, 0.0, 0.0]])), [[1.0, 2.0, 0.0]])


def test_newest_stamp_is_the_latest_dynamic_sample_of_a_frame():
    buffer = TransformBuffer()
    buffer.add(tf("odom", "base_link", 2 * S))
    buffer.add(tf("odom", "base_link", 1 * S))
    buffer.add(tf("base_link", "laser", 0), static=True)
    assert buffer.newest_stamp_ns("base_link") == 2 * S
    assert buffer.newest_stamp_ns("laser") is None
    assert buffer.newest_stamp_ns("map") is None


def test_quaternion_rotation_matches_the_cross_product_form():
    """The scalar rotation against its textbook form v + 2u×(u×v + w·v)."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        v = rng.normal(size=3)
        u, w = q[:3], q[3]
        expected = v + 2.0 * np.cross(u, np.cross(u, v) + w * v)
        np.testing.assert_allclose(quat_rotate(q, v), expected, atol=1e-12)
