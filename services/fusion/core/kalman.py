"""Kalman predict and gated update primitives for row-selection measurements.

Why not ``filterpy.kalman.ExtendedKalmanFilter`` itself: its ``update``
applies the correction before anything can look at the innovation, so the
Mahalanobis gate robot_localization applies *before* correcting
(``filter_base.cpp``, ``checkMahalanobisThreshold``) would need a second,
duplicate computation of S; its ``predict`` is the linear ``x = F·x`` (our
motion model is not); and every call deep-copies ``z`` and the prior and
posterior, which costs more than the algebra on an 8-element state. The
equations are filterpy's (``filterpy.kalman.update``, Joseph form) and the
tests check our numbers against it.

robot_localization's measurement model is a selection of state members,
``H = I[idx]``, so ``H·P·Hᵀ = P[idx, idx]`` and ``P·Hᵀ = P[:, idx]`` are taken
by indexing instead of matrix products.

Symbols (``ekf.cpp``, ``Ekf::correct``): x state, P its covariance, z the
measured members, R their covariance, y = z − H·x the innovation (angles
wrapped), S = H·P·Hᵀ + R, K = P·Hᵀ·S⁻¹, d² = yᵀ·S⁻¹·y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from mecanav.se2 import wrap_angle


class Outcome(Enum):
    """What an update did."""

    APPLIED = "applied"
    OUTLIER = "outlier"  # d² at or beyond the threshold²: state unchanged
    SINGULAR = "singular"  # S not invertible or the result not finite


@dataclass(frozen=True, slots=True)
class Update:
    """The posterior of one update (the prior itself unless ``APPLIED``)."""

    outcome: Outcome
    state: np.ndarray
    covariance: np.ndarray
    mahalanobis_sq: float


def predict_covariance(
    covariance: np.ndarray, jacobian: np.ndarray, noise: np.ndarray
) -> np.ndarray:
    """``P' = F·P·Fᵀ + Q`` (``ekf.cpp`` step 3).

    ``noise`` is the already-scaled process noise (robot_localization uses
    ``Q·Δt``). The product is symmetric up to rounding; :func:`gated_update`
    and the filter's output symmetrise, so this hot path does not.
    """
    p = jacobian @ covariance @ jacobian.T
    p += noise
    return p


def gated_update(
    state: np.ndarray,
    covariance: np.ndarray,
    members: np.ndarray,
    measured: np.ndarray,
    measured_covariance: np.ndarray,
    angle_mask: np.ndarray | None,
    threshold_sigma: float,
) -> Update:
    """Correct with a measurement of the state entries ``members``.

    Parameters
    ----------
    state, covariance
        Prior x (n,) and P (n, n); not modified.
    members
        Positions in ``state`` that the measurement observes (m,).
    measured, measured_covariance
        z (m,) and R (m, m), same units as the state entries.
    angle_mask
        (m,) booleans: which innovations are angles to wrap into [-π, π);
        ``None`` when none are.
    threshold_sigma
        Mahalanobis gate in standard deviations: the update is refused when
        d² ≥ threshold² (robot_localization's ``*_rejection_threshold``);
        ``inf`` accepts everything.
    """
    ph = covariance[:, members]
    s = ph[members] + measured_covariance
    y = measured - state[members]
    if angle_mask is not None:
        y[angle_mask] = wrap_angle(y[angle_mask])
    if len(y) == 1:
        return _scalar_update(state, covariance, members, ph, s, y, threshold_sigma)
    try:
        s_inv = np.linalg.inv(s)
    except np.linalg.LinAlgError:
        return Update(Outcome.SINGULAR, state, covariance, float("nan"))
    d2 = float(y @ s_inv @ y)
    if not math.isfinite(d2) or d2 < 0.0:
        return Update(Outcome.SINGULAR, state, covariance, d2)
    if d2 >= threshold_sigma * threshold_sigma:
        return Update(Outcome.OUTLIER, state, covariance, d2)
    gain = ph @ s_inv
    new_state = state + gain @ y
    # Joseph form (I − K·H)·P·(I − K·H)ᵀ + K·R·Kᵀ keeps P symmetric PSD
    # when K is rounded (ekf.cpp step 4; filterpy.kalman.update).
    i_kh = _identity(len(state))
    i_kh[:, members] -= gain
    new_cov = i_kh @ covariance @ i_kh.T
    new_cov += gain @ measured_covariance @ gain.T
    return _checked(state, covariance, new_state, new_cov, d2)


def _scalar_update(
    state: np.ndarray,
    covariance: np.ndarray,
    members: np.ndarray,
    ph: np.ndarray,
    s: np.ndarray,
    y: np.ndarray,
    threshold_sigma: float,
) -> Update:
    """:func:`gated_update` for one measured member, with scalar algebra.

    The same Joseph form, with H = eⱼᵀ and k = P·eⱼ/s: A = P − k·(P·eⱼ)ᵀ is
    (I − k·eⱼᵀ)·P, and A·(I − k·eⱼᵀ)ᵀ = A − (A·eⱼ)·kᵀ.
    """
    s00 = float(s[0, 0])
    y0 = float(y[0])
    if not s00 > 0.0:
        return Update(Outcome.SINGULAR, state, covariance, float("nan"))
    d2 = y0 * y0 / s00
    if not math.isfinite(d2):
        return Update(Outcome.SINGULAR, state, covariance, d2)
    if d2 >= threshold_sigma * threshold_sigma:
        return Update(Outcome.OUTLIER, state, covariance, d2)
    column = ph[:, 0]
    gain = column * (1.0 / s00)
    new_state = state + gain * y0
    j = int(members[0])
    a = covariance - np.outer(gain, column)
    new_cov = a - np.outer(a[:, j], gain)
    new_cov += np.outer(gain, gain) * (s00 - float(covariance[j, j]))
    return _checked(state, covariance, new_state, new_cov, d2)


def _checked(
    state: np.ndarray,
    covariance: np.ndarray,
    new_state: np.ndarray,
    new_cov: np.ndarray,
    d2: float,
) -> Update:
    """Symmetrise the posterior; refuse it if it is not finite or not PD-ish."""
    new_cov = 0.5 * (new_cov + new_cov.T)
    # One sum catches any NaN or inf in either result.
    if not math.isfinite(float(new_state.sum()) + float(new_cov.sum())):
        return Update(Outcome.SINGULAR, state, covariance, d2)
    if float(np.diagonal(new_cov).min()) <= 0.0:
        return Update(Outcome.SINGULAR, state, covariance, d2)
    return Update(Outcome.APPLIED, new_state, new_cov, d2)


_IDENTITIES: dict[int, np.ndarray] = {}


def _identity(n: int) -> np.ndarray:
    """A fresh n × n identity (copied from a cached one: cheaper than np.eye)."""
    eye = _IDENTITIES.get(n)
    if eye is None:
        eye = _IDENTITIES[n] = np.eye(n)
    return eye.copy()
