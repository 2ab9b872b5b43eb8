"""Mounting rotations: presets, roll-pitch-yaw and quaternions in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanav.geometry import matrix_to_quat, quat_multiply, rpy_to_matrix
from services.imu_bridge.core import Mounting, MountingError

G = 9.80665


def quat_z(angle: float) -> np.ndarray:
    return np.array([0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)])


def test_flat_phone_at_rest_measures_gravity_up_in_base_link() -> None:
    flat = Mounting.preset("flat")
    np.testing.assert_allclose(flat.vector([0.0, 0.0, G]), [0.0, 0.0, G])


def test_flat_phone_top_edge_is_forward_and_right_edge_is_minus_y() -> None:
    flat = Mounting.preset("flat")
    np.testing.assert_allclose(flat.vector([0.0, 1.0, 0.0]), [1.0, 0.0, 0.0])
    np.testing.assert_allclose(flat.vector([1.0, 0.0, 0.0]), [0.0, -1.0, 0.0])


def test_upright_phone_at_rest_feels_gravity_along_its_y() -> None:
    """Standing in portrait the accelerometer reads +g on y; base_link sees +g on z."""
    upright = Mounting.preset("upright")
    np.testing.assert_allclose(upright.vector([0.0, G, 0.0]), [0.0, 0.0, G])
    # The screen faces backwards: out of the screen is −x.
    np.testing.assert_allclose(upright.vector([0.0, 0.0, 1.0]), [-1.0, 0.0, 0.0])


def test_yaw_rate_of_a_flat_phone_is_the_robots_yaw_rate() -> None:
    flat = Mounting.preset("flat")
    np.testing.assert_allclose(flat.vector([0.0, 0.0, 0.3]), [0.0, 0.0, 0.3])


def test_flat_preset_is_a_yaw_of_minus_90_deg() -> None:
    np.testing.assert_allclose(
        Mounting.preset("flat").rotation,
        rpy_to_matrix(0.0, 0.0, -math.pi / 2),
        atol=1e-15,
    )


def test_rpy_is_fixed_axis_x_then_y_then_z() -> None:
    """Roll 90° takes y to z; a following yaw 90° leaves that z alone."""
    r = rpy_to_matrix(math.pi / 2, 0.0, math.pi / 2)
    np.testing.assert_allclose(r @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(r @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)


def test_covariance_rotates_as_r_c_rt() -> None:
    c = np.diag([1.0, 4.0, 9.0])
    rotated = Mounting.preset("flat").covariance(c)
    np.testing.assert_allclose(rotated, np.diag([4.0, 1.0, 9.0]), atol=1e-15)
    isotropic = np.eye(3) * 0.0025
    np.testing.assert_allclose(
        Mounting.from_rpy(0.3, -0.2, 1.1).covariance(isotropic), isotropic, atol=1e-15
    )


def test_level_flat_phone_facing_north_puts_base_link_facing_north() -> None:
    """Phone axes = ENU when its top points north; the robot's x then points north,
    which is yaw +90° from east."""
    q = Mounting.preset("flat").orientation(np.array([0.0, 0.0, 0.0, 1.0]))
    np.testing.assert_allclose(q, quat_z(math.pi / 2), atol=1e-12)


def test_orientation_of_a_turned_robot_turns_with_it() -> None:
    flat = Mounting.preset("flat")
    q_phone = quat_z(0.4)  # robot turned 0.4 rad left: the phone turned with it
    np.testing.assert_allclose(
        flat.orientation(q_phone), quat_z(math.pi / 2 + 0.4), atol=1e-12
    )


def test_identity_mounting_keeps_every_quantity() -> None:
    identity = Mounting.from_rpy(0.0, 0.0, 0.0)
    q = np.array([0.5, 0.5, -0.5, 0.5])
    np.testing.assert_allclose(identity.orientation(q), q)


def test_matrix_quaternion_round_trips_through_rotation_of_vectors() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        r = rpy_to_matrix(*rng.uniform(-math.pi, math.pi, 3))
        q = matrix_to_quat(r)
        v = rng.normal(size=3)
        qv = np.concatenate([v, [0.0]])
        conj = q * [-1, -1, -1, 1]
        rotated = quat_multiply(quat_multiply(q, qv), conj)[:3]
        np.testing.assert_allclose(rotated, r @ v, atol=1e-12)


def test_unknown_preset_and_improper_rotation_are_refused() -> None:
    with pytest.raises(MountingError, match="'sideways'"):
        Mounting.preset("sideways")
    with pytest.raises(MountingError, match="proper rotation"):
        Mounting(rotation=np.diag([1.0, 1.0, -1.0]))


def test_mounting_keeps_a_copy_of_the_callers_matrix() -> None:
    r = np.eye(3)
    m = Mounting(rotation=r)
    r[0, 0] = 5.0
    assert m.rotation[0, 0] == 1.0
