"""Cropping a map to what has been seen, so a mostly unknown canvas is not sent."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Window:
    """Rows ``row0:row0 + rows`` and columns ``col0:col0 + cols`` of a grid."""

    row0: int
    col0: int
    rows: int
    cols: int


def known_window(cells: np.ndarray, pad_cells: int) -> Window | None:
    """The smallest window holding every known (≠ -1) cell, grown by
    ``pad_cells`` on each side (clipped to the grid); None if nothing is known.
    """
    known = cells != -1
    rows = np.flatnonzero(known.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(known.any(axis=0))
    r0 = max(0, int(rows[0]) - pad_cells)
    r1 = min(cells.shape[0], int(rows[-1]) + 1 + pad_cells)
    c0 = max(0, int(cols[0]) - pad_cells)
    c1 = min(cells.shape[1], int(cols[-1]) + 1 + pad_cells)
    return Window(row0=r0, col0=c0, rows=r1 - r0, cols=c1 - c0)
