"""The gated Kalman update against closed forms and filterpy's own update."""

import math

import numpy as np
import pytest
from filterpy.kalman import update as filterpy_update

from services.fusion.core.kalman import Outcome, gated_update, predict_covariance


def _update(x, p, members, z, r, threshold=math.inf, angles=None):
    members = np.asarray(members, dtype=np.intp)
    return gated_update(
        np.asarray(x, float), np.asarray(p, float), members,
        np.asarray(z, float), np.asarray(r, float), angles, threshold,
    )  # fmt: skip


def test_update_with_identity_h_is_the_inverse_variance_weighted_mean():
    """Two Gaussian estimates fuse to Σ(x/σ²)/Σ(1/σ²), variance 1/Σ(1/σ²)."""
    x = np.array([1.0, -2.0, 0.5])
    var_x = np.array([0.04, 1.0, 0.25])
    z = np.array([1.3, -1.0, 0.0])
    var_z = np.array([0.01, 1.0, 0.75])
    result = _update(x, np.diag(var_x), [0, 1, 2], z, np.diag(var_z))
    mean = (x / var_x + z / var_z) / (1 / var_x + 1 / var_z)
    var = 1 / (1 / var_x + 1 / var_z)
    assert result.outcome is Outcome.APPLIED
    np.testing.assert_allclose(result.state, mean, rtol=1e-12)
    np.testing.assert_allclose(result.covariance, np.diag(var), atol=1e-15)


def test_update_with_correlated_covariances_is_the_information_form():
    """Full P and R: x⁺ = (P⁻¹ + R⁻¹)⁻¹ (P⁻¹x + R⁻¹z), P⁺ = (P⁻¹ + R⁻¹)⁻¹."""
    rng = np.random.default_rng(0)
    a = rng.normal(size=(4, 4))
    b = rng.normal(size=(4, 4))
    p = a @ a.T + 0.1 * np.eye(4)
    r = b @ b.T + 0.1 * np.eye(4)
    x, z = rng.normal(size=4), rng.normal(size=4)
    result = _update(x, p, [0, 1, 2, 3], z, r)
    info = np.linalg.inv(p) + np.linalg.inv(r)
    expected = np.linalg.solve(info, np.linalg.solve(p, x) + np.linalg.solve(r, z))
    np.testing.assert_allclose(result.state, expected, rtol=1e-9)
    np.testing.assert_allclose(result.covariance, np.linalg.inv(info), rtol=1e-9)


@pytest.mark.parametrize("members", [[2, 3, 5], [4]])
def test_partial_update_matches_filterpy_with_a_selection_matrix(members):
    rng = np.random.default_rng(1)
    a = rng.normal(size=(8, 8))
    p = a @ a.T + 0.01 * np.eye(8)
    x = rng.normal(size=8)
    h = np.eye(8)[members]
    z = rng.normal(size=len(members))
    r = np.diag([0.1, 0.2, 0.3][: len(members)])
    ours = _update(x, p, members, z, r)
    x_ref, p_ref = filterpy_update(x, p, z, r, h)
    np.testing.assert_allclose(ours.state, x_ref, rtol=1e-10)
    np.testing.assert_allclose(ours.covariance, p_ref, rtol=1e-10, atol=1e-14)


def test_gate_refuses_an_outlier_and_leaves_the_state_unchanged():
    """d² = y²/(P + R): 1 m off with P + R = 0.02 m² is 7.07σ > 5σ."""
    x = np.array([0.0, 0.0])
    p = np.diag([0.01, 0.01])
    outlier = _update(x, p, [0], [1.0], [[0.01]], threshold=5.0)
    assert outlier.outcome is Outcome.OUTLIER
    assert outlier.mahalanobis_sq == 1.0 / 0.02
    assert outlier.state is x and outlier.covariance is p
    inlier = _update(x, p, [0], [0.5], [[0.01]], threshold=5.0)  # 3.5σ
    assert inlier.outcome is Outcome.APPLIED
    assert math.isclose(inlier.state[0], 0.25)


def test_yaw_innovation_wraps_across_pi():
    """Prior 3.1 rad, measurement -3.1 rad: the short way is +0.083 rad."""
    result = _update([3.1], [[1.0]], [0], [-3.1], [[1.0]], angles=np.array([True]))
    step = 2 * math.pi - 6.2
    assert math.isclose(result.state[0], 3.1 + step / 2, rel_tol=1e-12)


def test_predicted_covariance_is_f_p_ft_plus_q():
    rng = np.random.default_rng(2)
    f = np.eye(3) + 0.1 * rng.normal(size=(3, 3))
    a = rng.normal(size=(3, 3))
    p = a @ a.T
    q = np.diag([0.1, 0.2, 0.3])
    out = predict_covariance(p, f, q)
    np.testing.assert_allclose(out, f @ p @ f.T + q, rtol=1e-12)


def test_singular_innovation_covariance_is_refused():
    result = _update([0.0, 0.0], np.zeros((2, 2)), [0, 1], [1.0, 1.0],
                     np.zeros((2, 2)))  # fmt: skip
    assert result.outcome is Outcome.SINGULAR
