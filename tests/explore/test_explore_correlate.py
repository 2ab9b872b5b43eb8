"""The FFT correlation behind information gain equals the direct sum."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from services.explore.core.frontiers import _correlate


def test_fft_correlation_matches_ndimage_for_the_disc_and_its_moments():
    rng = np.random.default_rng(0)
    unknown = (rng.random((70, 90)) < 0.3).astype(float)
    r = 15
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    disc = (xx * xx + yy * yy <= r * r).astype(float)
    for kernel in (disc, disc * xx, disc * yy):
        direct = ndimage.correlate(unknown, kernel, mode="constant")
        np.testing.assert_allclose(_correlate(unknown, kernel), direct, atol=1e-9)
