"""Resampling and KLD sampling (Probabilistic Robotics table 4.4; Fox 2003)."""

from __future__ import annotations

import numpy as np
from scipy import stats

from services.amcl.core import kld_count, kld_limit, low_variance_resample, normalise


def test_low_variance_resampling_of_equal_weights_keeps_every_particle():
    rng = np.random.default_rng(0)
    for n in (1, 7, 500, 2000):
        idx = low_variance_resample(np.full(n, 1.0 / n), n, rng)
        np.testing.assert_array_equal(idx, np.arange(n))


def test_low_variance_resampling_copies_in_proportion_to_weight():
    # With weights 1/2, 1/4, 1/4 and 8 draws the pointers are 1/8 apart,
    # so the counts are exactly 4, 2, 2 whatever the random offset.
    rng = np.random.default_rng(0)
    for _ in range(20):
        idx = low_variance_resample(np.array([0.5, 0.25, 0.25]), 8, rng)
        np.testing.assert_array_equal(np.bincount(idx, minlength=3), [4, 2, 2])


def test_low_variance_resampling_never_draws_a_zero_weight_particle():
    rng = np.random.default_rng(3)
    w = normalise(np.array([0.0, 1.0, 0.0, 3.0, 0.0]))
    idx = low_variance_resample(w, 1000, rng)
    assert set(np.unique(idx)) == {1, 3}


def test_normalise_sums_to_one_and_falls_back_to_uniform():
    w = normalise(np.array([1.0, 3.0, 4.0]))
    np.testing.assert_allclose(w, [0.125, 0.375, 0.5])
    np.testing.assert_allclose(normalise(np.zeros(4)), np.full(4, 0.25))


def test_kld_bound_matches_fox_closed_form_for_known_k():
    # Fox 2003 eq. 8 with eps = 0.05, z = 0.99 (amcl's use of kld_z), by hand:
    # k = 2: 1/(0.1) * (1 - 2/9 + sqrt(2/9)*0.99)^3 = 19.27... -> 20.
    # k = 50: 49/0.1 * (1 - 2/441 + sqrt(2/441)*0.99)^3 = 587.4... -> 588.
    np.testing.assert_array_equal(
        kld_limit(np.array([2, 50]), 0.05, 0.99, 1, 100_000), [20, 588]
    )


def test_kld_bound_approximates_the_chi_square_quantile():
    # The bound is Wilson-Hilferty's chi²_{k-1, 1-δ} / (2ε) (Fox 2003, eq. 7).
    z = stats.norm.ppf(0.99)
    for k in (20, 100, 1000):
        exact = stats.chi2.ppf(0.99, k - 1) / (2 * 0.05)
        got = kld_limit(k, 0.05, z, 1, 10**9)
        assert abs(got - exact) / exact < 0.01


def test_kld_bound_clamps_and_asks_for_the_maximum_with_one_bin():
    assert kld_limit(1, 0.05, 0.99, 500, 2000) == 2000
    assert kld_limit(3, 0.05, 0.99, 500, 2000) == 500
    assert kld_limit(10_000, 0.05, 0.99, 500, 2000) == 2000


def test_kld_sampling_keeps_fewer_draws_when_they_share_few_bins():
    rng = np.random.default_rng(0)
    concentrated = rng.integers(0, 5, size=2000)
    spread = rng.integers(0, 5000, size=2000)
    assert kld_count(concentrated, 0.05, 0.99, 500, 2000) == 500
    assert kld_count(spread, 0.05, 0.99, 500, 2000) == 2000


def test_kld_sampling_stops_at_the_first_draw_meeting_its_bound():
    # 100 draws in 100 distinct bins: after m draws k = m, and the bound
    # n(k) exceeds k until ... never: so all draws are kept (capped).
    keys = np.arange(100)
    assert kld_count(keys, 0.05, 0.99, 10, 100) == 100
    # 30 distinct bins then repeats: stops when m >= n(30).
    keys = np.concatenate([np.arange(30), np.zeros(1000, np.int64)])
    n30 = int(kld_limit(30, 0.05, 0.99, 1, 10**6))
    assert kld_count(keys, 0.05, 0.99, 1, 2000) == n30
