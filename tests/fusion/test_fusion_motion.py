"""Motion models against closed-form trajectories and finite differences."""

import math

import numpy as np
import pytest

from services.fusion.core.motion import planar_transition, spatial_transition


def _planar(x=0.0, y=0.0, yaw=0.0, vx=0.0, vy=0.0, w=0.0, ax=0.0, ay=0.0):
    return np.array([x, y, yaw, vx, vy, w, ax, ay])


@pytest.mark.parametrize("heading", [0.0, 0.7, -2.5, math.pi / 2])
def test_constant_body_velocity_drives_a_straight_line_at_the_heading(heading):
    """Body (vx, vy) rotated by θ: p(T) = p₀ + R(θ)·v·T (the seed's dead
    reckoning got this wrong, docs/thesis.md §Dead reckoning)."""
    s = _planar(x=1.0, y=2.0, yaw=heading, vx=0.3, vy=-0.1)
    t = 4.0
    out = planar_transition(s, t).state
    c, sn = math.cos(heading), math.sin(heading)
    assert out[0] == pytest.approx(1.0 + (0.3 * c + 0.1 * sn) * t, abs=1e-12)
    assert out[1] == pytest.approx(2.0 + (0.3 * sn - 0.1 * c) * t, abs=1e-12)
    assert out[2] == pytest.approx(heading, abs=1e-12)


@pytest.mark.parametrize("w", [0.5, -1.3, 1e-4])
def test_constant_twist_follows_the_closed_form_arc(w):
    """vx = v, ω constant: a circle of radius v/ω,
    x = (v/ω)(sin(θ₀+ωT) − sin θ₀), y = (v/ω)(cos θ₀ − cos(θ₀+ωT))."""
    v, yaw0, t = 0.4, 0.3, 2.0
    out = planar_transition(_planar(yaw=yaw0, vx=v, w=w), t).state
    r = v / w
    assert out[0] == pytest.approx(r * (math.sin(yaw0 + w * t) - math.sin(yaw0)))
    assert out[1] == pytest.approx(r * (math.cos(yaw0) - math.cos(yaw0 + w * t)))
    assert out[2] == pytest.approx(yaw0 + w * t)


def test_strafing_while_turning_is_exact_in_one_step_or_many():
    """Exact SE(2) integration composes: one 3 s step = 300 steps of 10 ms."""
    s = _planar(vx=0.2, vy=0.15, w=0.8)
    one = planar_transition(s, 3.0).state
    many = s
    for _ in range(300):
        many = planar_transition(many, 0.01).state
    np.testing.assert_allclose(one, many, atol=1e-12)


def test_body_acceleration_integrates_to_half_a_t_squared():
    out = planar_transition(_planar(yaw=math.pi / 2, ax=0.5), 2.0).state
    np.testing.assert_allclose(out[:2], [0.0, 1.0], atol=1e-12)
    assert out[3] == pytest.approx(1.0)


def _numeric_jacobian(f, s, dt, eps=1e-6):
    cols = []
    for i in range(len(s)):
        d = np.zeros(len(s))
        d[i] = eps
        plus, minus = f(s + d, dt).state, f(s - d, dt).state
        cols.append((plus - minus) / (2 * eps))
    return np.column_stack(cols)


@pytest.mark.parametrize("w", [0.9, 1e-3, 0.0])
def test_planar_jacobian_matches_finite_differences(w):
    rng = np.random.default_rng(0)
    s = rng.normal(size=8)
    s[2] = 0.4
    s[5] = w
    analytic = planar_transition(s, 0.5).jacobian
    np.testing.assert_allclose(
        analytic, _numeric_jacobian(planar_transition, s, 0.5), atol=1e-7
    )


def test_spatial_jacobian_matches_finite_differences():
    rng = np.random.default_rng(1)
    s = rng.normal(size=15) * 0.5
    analytic = spatial_transition(s, 0.1).jacobian
    np.testing.assert_allclose(
        analytic, _numeric_jacobian(spatial_transition, s, 0.1), atol=1e-7
    )


def test_spatial_model_with_level_attitude_moves_like_first_order_planar():
    s = np.zeros(15)
    s[5], s[6], s[7], s[11] = 0.6, 0.3, 0.1, 0.0
    out = spatial_transition(s, 1.0).state
    c, sn = math.cos(0.6), math.sin(0.6)
    np.testing.assert_allclose(out[:2], [0.3 * c - 0.1 * sn, 0.3 * sn + 0.1 * c])
    assert out[2] == 0.0
