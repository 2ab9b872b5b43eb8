"""Synthetic scenes for the SLAM tests: rooms of line segments and a ray caster."""

from __future__ import annotations

import numpy as np


def room() -> np.ndarray:
    """(S, 4) segments ``x0 y0 x1 y1`` of an 8 × 6 m room with a few features, m."""
    walls = [
        (-4, -3, 4, -3),
        (4, -3, 4, 3),
        (4, 3, -4, 3),
        (-4, 3, -4, -3),
        (-1.5, -3, -1.5, -1.2),  # a stub wall
        (1.0, 1.0, 2.2, 1.0),  # a table edge
        (2.2, 1.0, 2.2, 1.6),
        (-3.0, 1.5, -2.4, 2.3),  # a slanted cabinet
        (2.8, -2.2, 3.4, -1.6),
    ]
    return np.array(walls, dtype=np.float64)


def square_loop_world(side_m: float = 10.0, width_m: float = 2.0) -> np.ndarray:
    """Segments of a square corridor ring around a block, with door notches
    so that places along the loop differ, m."""
    h = side_m / 2.0
    o = h + width_m / 2.0
    i = h - width_m / 2.0
    segs = [
        (-o, -o, o, -o),
        (o, -o, o, o),
        (o, o, -o, o),
        (-o, o, -o, -o),
        (-i, -i, i, -i),
        (i, -i, i, i),
        (i, i, -i, i),
        (-i, i, -i, -i),
    ]
    rng = np.random.default_rng(7)
    for k in range(24):
        side = k % 4
        t = rng.uniform(-i + 0.5, i - 0.5)
        d = rng.uniform(0.2, 0.5)
        if side == 0:
            segs.append((t, -o, t, -o + d))
        elif side == 1:
            segs.append((o, t, o - d, t))
        elif side == 2:
            segs.append((t, o, t, o - d))
        else:
            segs.append((-o, t, -o + d, t))
    return np.array(segs, dtype=np.float64)


def cast(
    segments: np.ndarray, pose: np.ndarray, angles: np.ndarray, max_range_m: float
) -> np.ndarray:
    """Ranges from ``pose`` (x, y, yaw) along beam ``angles`` to the nearest
    segment; ``inf`` where nothing lies within ``max_range_m``."""
    a = pose[2] + angles
    dx, dy = np.cos(a)[:, None], np.sin(a)[:, None]
    px, py = segments[:, 0][None], segments[:, 1][None]
    ex, ey = (
        (segments[:, 2] - segments[:, 0])[None],
        (segments[:, 3] - segments[:, 1])[None],
    )
    ox, oy = pose[0] - px, pose[1] - py
    den = dx * ey - dy * ex
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ex * oy - ey * ox) / den
        u = (dx * oy - dy * ox) / den
    ok = (np.abs(den) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1)
    t = np.where(ok, t, np.inf).min(axis=1)
    return np.where(t <= max_range_m, t, np.inf)
