"""Motion models: exact with zero noise, textbook moments with noise.

Sources: amcl's omni model (amcl_odom.cpp), Probabilistic Robotics table 5.6.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanav.se2 import Pose2
from services.amcl.config import OdomConfig
from services.amcl.core import MOTION_MODELS, sample_diff, sample_omni_corrected

QUIET = OdomConfig(alpha1=0.0, alpha2=0.0, alpha3=0.0, alpha4=0.0, alpha5=0.0)


@pytest.mark.parametrize("model", sorted(MOTION_MODELS))
def test_motion_model_with_zero_noise_moves_particles_exactly_by_the_odometry_delta(
    model,
):
    rng = np.random.default_rng(0)
    old = Pose2(x=1.0, y=-2.0, yaw=0.4)
    new = Pose2(x=1.3, y=-1.8, yaw=0.9)
    particles = np.column_stack(
        [rng.uniform(-5, 5, 50), rng.uniform(-5, 5, 50), rng.uniform(-3, 3, 50)]
    )
    out = MOTION_MODELS[model](particles, old, new, QUIET, rng)
    step = old.inverse().compose(new)
    for p, q in zip(particles, out, strict=True):
        want = Pose2.from_array(p).compose(step)
        np.testing.assert_allclose(q[:2], [want.x, want.y], atol=1e-12)
        assert math.isclose(
            math.remainder(q[2] - want.yaw, 2 * math.pi), 0.0, abs_tol=1e-12
        )


def test_motion_models_do_not_mutate_the_callers_particles():
    rng = np.random.default_rng(0)
    particles = np.zeros((10, 3))
    for model in MOTION_MODELS.values():
        model(particles, Pose2(), Pose2(x=0.3), OdomConfig(), rng)
    assert not particles.any()


def test_omni_corrected_sample_moments_match_the_closed_form():
    # A straight 1 m move along the heading: x = δt + e_trans, y = -e_strafe,
    # yaw = e_rot, with variances α3·δt², α5·δt², α2·δt² (δr = 0).
    cfg = OdomConfig(alpha1=0.0, alpha2=0.01, alpha3=0.04, alpha4=0.0, alpha5=0.02)
    rng = np.random.default_rng(1)
    out = sample_omni_corrected(np.zeros((200_000, 3)), Pose2(), Pose2(x=1.0), cfg, rng)
    np.testing.assert_allclose(out.mean(axis=0), [1.0, 0.0, 0.0], atol=3e-3)
    np.testing.assert_allclose(np.cov(out.T), np.diag([0.04, 0.02, 0.01]), atol=1.5e-3)


def test_omni_uses_amcls_expressions_as_standard_deviations():
    # amcl's omni (the seed's): σ_trans = α3·δt² = 0.25 · 0.2² = 0.01 m.
    cfg = OdomConfig()
    rng = np.random.default_rng(2)
    out = MOTION_MODELS["omni"](np.zeros((100_000, 3)), Pose2(), Pose2(x=0.2), cfg, rng)
    assert out[:, 0].std() == pytest.approx(0.25 * 0.2**2, rel=0.02)
    assert out[:, 1].std() == pytest.approx(0.1 * 0.2**2, rel=0.02)


def test_diff_model_moments_for_a_pure_rotation():
    # Table 5.6 with δtrans = 0, δrot1 = 0 (amcl: bearing ignored under 1 cm),
    # δrot2 = θ: yaw ~ N(θ, α1·θ²), forward slip ~ N(0, α4·θ²), no sideways.
    theta = 0.8
    cfg = OdomConfig(alpha1=0.05, alpha2=0.0, alpha3=0.0, alpha4=0.02)
    rng = np.random.default_rng(3)
    out = sample_diff(np.zeros((200_000, 3)), Pose2(), Pose2(yaw=theta), cfg, rng)
    assert out[:, 2].mean() == pytest.approx(theta, abs=2e-3)
    assert out[:, 2].var() == pytest.approx(0.05 * theta**2, rel=0.02)
    assert out[:, 0].var() == pytest.approx(0.02 * theta**2, rel=0.02)
    np.testing.assert_allclose(out[:, 1], 0.0, atol=1e-12)


def test_diff_model_moments_for_a_straight_move():
    # δrot1 = δrot2 = 0, δtrans = d: yaw = e1 + e2, each variance α2·d².
    d = 1.0
    cfg = OdomConfig(alpha1=0.0, alpha2=0.001, alpha3=0.01, alpha4=0.0)
    rng = np.random.default_rng(4)
    out = sample_diff(np.zeros((200_000, 3)), Pose2(), Pose2(x=d), cfg, rng)
    assert out[:, 2].var() == pytest.approx(2 * 0.001 * d**2, rel=0.02)
    assert out[:, 0].mean() == pytest.approx(d, abs=2e-3)
    # x = t·cos(e1), y = t·sin(e1): var y ≈ d²·α2·d² for small e1.
    assert out[:, 1].var() == pytest.approx(0.001, rel=0.03)
