"""Mecanum kinematics (seed thesis §2.2): the 3-row pseudo-inverse of
docs/thesis.md §Forward kinematics matrix."""

from __future__ import annotations

import math

import numpy as np
import pytest

from schemas import Quaternion
from services.base_driver.core import GeometryError
from services.base_driver.core.kinematics import (
    MecanumKinematics,
)

KIN = MecanumKinematics(0.1, 0.1)


def test_inverse_then_forward_is_identity_on_random_twists() -> None:
    rng = np.random.default_rng(0)
    twists = rng.uniform(-2.0, 2.0, size=(1000, 3))
    np.testing.assert_allclose(KIN.forward(KIN.inverse(twists)), twists, atol=1e-12)


def test_pseudo_inverse_is_the_left_inverse_of_the_jacobian() -> None:
    np.testing.assert_allclose(KIN.pseudo_inverse @ KIN.jacobian, np.eye(3), atol=1e-15)
    j = KIN.jacobian
    np.testing.assert_allclose(np.linalg.pinv(j), KIN.pseudo_inverse, atol=1e-12)


def test_inverse_matches_the_seed_equations() -> None:
    """v1 = vx − vy − (a+b)ω, v2 = vx + vy + (a+b)ω, v3 = vx + vy − (a+b)ω, v4 = …"""
    vx, vy, w = 0.3, -0.2, 0.5
    np.testing.assert_allclose(
        KIN.inverse(np.array([vx, vy, w])),
        [vx - vy - 0.2 * w, vx + vy + 0.2 * w, vx + vy - 0.2 * w, vx - vy + 0.2 * w],
    )


def test_forward_matches_the_seed_code_not_the_printed_four_row_matrix() -> None:
    v = np.array([0.1, 0.4, -0.3, 0.2])
    t = KIN.body_twist(v)
    assert t.vx_mps == pytest.approx(v.sum() / 4)
    assert t.vy_mps == pytest.approx((-v[0] + v[1] + v[2] - v[3]) / 4)
    assert t.wz_rad_s == pytest.approx((-v[0] + v[1] - v[2] + v[3]) / (4 * 0.2))


def test_rigid_motions_have_no_slip_residual() -> None:
    rng = np.random.default_rng(1)
    wheels = KIN.inverse(rng.normal(size=(50, 3)))
    np.testing.assert_allclose(KIN.slip_residual(wheels), 0.0, atol=1e-12)
    assert KIN.slip_residual(np.array([0.1, 0.0, 0.0, 0.0])) == pytest.approx(0.05)


def test_bad_geometry_is_refused_with_the_values() -> None:
    with pytest.raises(GeometryError, match="a=0.0 m"):
        MecanumKinematics(0.0, 0.1)


def test_the_dmp_quaternions_yaw_is_right_handed() -> None:
    half = math.radians(30.0) / 2
    q = Quaternion(w=math.cos(half), z=math.sin(half))
    assert q.yaw == pytest.approx(math.radians(30.0))


def test_yaw_is_the_negative_of_i2cdevlib_when_level() -> None:
    """docs/devices.md: i2cdevlib yaw = atan2(2xy − 2wz, 2w² + 2x² − 1)."""
    w, x, y, z = 0.9, 0.0, 0.0, -math.sqrt(1 - 0.81)
    i2cdevlib = math.atan2(2 * x * y - 2 * w * z, 2 * w * w + 2 * x * x - 1)
    assert Quaternion(w=w, x=x, y=y, z=z).yaw == pytest.approx(-i2cdevlib)
