"""Thinning long arrays for display: evenly spaced rows, first and last kept."""

from __future__ import annotations

import numpy as np


def evenly(rows: np.ndarray, max_rows: int) -> np.ndarray:
    """At most ``max_rows`` rows of ``rows``, evenly spaced, in order.

    The first and last rows are always kept (a path's start and goal); an
    array short enough comes back as it is (a copy).
    """
    if max_rows < 1:
        raise ValueError(f"expected max_rows >= 1, got {max_rows}")
    n = len(rows)
    if n <= max_rows:
        return np.array(rows, copy=True)
    if max_rows == 1:
        return np.array(rows[-1:], copy=True)
    index = np.round(np.linspace(0, n - 1, max_rows)).astype(int)
    return np.array(rows[index], copy=True)
