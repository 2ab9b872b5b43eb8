"""Resampling: low-variance (systematic) draws and KLD-sampling's particle count."""

from __future__ import annotations

import numpy as np


def normalise(weights: np.ndarray) -> np.ndarray:
    """Weights scaled to sum to one; uniform if they sum to zero or less."""
    total = float(weights.sum())
    if not np.isfinite(total) or total <= 0.0:
        return np.full(weights.shape, 1.0 / weights.size)
    return weights / total


def low_variance_resample(
    weights: np.ndarray, n: int, rng: np.random.Generator
) -> np.ndarray:
    """Indices of ``n`` draws from normalised ``weights``, O(N + n).

    Probabilistic Robotics table 4.4: one random offset ``r ~ U[0, 1/n)``,
    then the pointers ``r + m/n`` walk the cumulative weights once. With
    equal weights and ``n = N`` every particle is kept exactly once.
    """
    cdf = np.cumsum(weights)
    cdf /= cdf[-1]
    u = (rng.random() + np.arange(n)) / n
    return np.minimum(np.searchsorted(cdf, u, side="right"), len(weights) - 1)


def kld_limit(
    k: np.ndarray | int, err: float, z: float, n_min: int, n_max: int
) -> np.ndarray:
    """Particles needed for ``k`` occupied histogram bins (Fox 2003, eq. 8).

    ``n = (k-1)/(2ε) · (1 - 2/(9(k-1)) + sqrt(2/(9(k-1)))·z)³``, the
    Wilson-Hilferty approximation of ``χ²_{k-1,1-δ}/(2ε)``, clamped to
    ``[n_min, n_max]``. As amcl, ``z`` is the normal quantile itself (the
    seed's ``kld_z = 0.99`` is used as ``z``, not as a probability) and
    ``k <= 1`` asks for ``n_max``.
    """
    k = np.asarray(k, dtype=np.float64)
    km1 = np.maximum(k - 1.0, 1.0)
    b = 2.0 / (9.0 * km1)
    n = np.ceil(km1 / (2.0 * err) * (1.0 - b + np.sqrt(b) * z) ** 3)
    n = np.where(k <= 1.0, n_max, n)
    return np.clip(n, n_min, n_max).astype(np.int64)


def kld_count(
    bin_keys: np.ndarray, err: float, z: float, n_min: int, n_max: int
) -> int:
    """How many of these draws KLD-sampling keeps (Fox 2003, table 1).

    ``bin_keys`` are the histogram bins of candidate draws in the order they
    were drawn. Sampling stops at the first draw count ``m`` with
    ``m >= n(k_m)``, ``k_m`` the bins occupied by the first ``m`` draws — the
    sequential rule, evaluated for all prefixes at once.
    """
    _, first = np.unique(bin_keys, return_index=True)
    is_new = np.zeros(bin_keys.size, dtype=np.int64)
    is_new[first] = 1
    k = np.cumsum(is_new)
    m = np.arange(1, bin_keys.size + 1)
    done = np.flatnonzero(m >= kld_limit(k, err, z, n_min, n_max))
    return int(done[0] + 1) if done.size else int(bin_keys.size)
