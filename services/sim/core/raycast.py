"""Vectorised ray casting of N beams against a grid, circles and oriented boxes.

Every caster returns :class:`Hits`: the distance to the first surface along
each beam (``inf`` when none within ``max_range_m``) and the cosine of the
angle between the beam and that surface's normal (1 = head-on, 0 = grazing).

- Grid: exact cell traversal (Amanatides & Woo, 1987) done for all beams at
  once: the cells a beam enters across vertical and across horizontal grid
  lines are looked up in two (N, K) arrays, and the nearer first solid entry
  wins, so no cell is skipped as a fixed-step march can skip corners.
- Circles and boxes are exact: a ray-circle quadratic and the slab method in
  the box's own frame. Both are surfaces: a beam starting inside one hits its
  far side (a robot inside a ring of radius r sees r on every beam).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Hits:
    """Distance (m) to the first surface per beam and |cos| of its incidence."""

    range_m: np.ndarray
    cos_incidence: np.ndarray

    @staticmethod
    def none(n: int) -> Hits:
        return Hits(range_m=np.full(n, np.inf), cos_incidence=np.zeros(n))

    def nearest(self, other: Hits) -> Hits:
        """Per beam, whichever of the two hits is closer."""
        closer = other.range_m < self.range_m
        return Hits(
            range_m=np.where(closer, other.range_m, self.range_m),
            cos_incidence=np.where(closer, other.cos_incidence, self.cos_incidence),
        )


def _axis_hits(
    padded: np.ndarray,
    g_along: np.ndarray,
    d_along: np.ndarray,
    g_across: np.ndarray,
    d_across: np.ndarray,
    t_lo: np.ndarray,
    t_hi: np.ndarray,
    transpose: bool,
) -> np.ndarray:
    """Ray parameter (cells) of the first solid cell entered across one axis's lines.

    Only crossings with ``t_lo <= t <= t_hi`` (per beam) are examined.
    ``padded`` is the solid grid with a one-cell empty border. ``g_along`` and
    ``d_along`` are the start and direction along the axis whose grid lines
    are crossed, ``g_across``/``d_across`` the other axis. Returns (N,)
    parameters, ``inf`` where no solid cell is entered in the window.
    """
    n = g_along.shape[0]
    width = padded.shape[1]
    limit = padded.shape[0] - 1 if transpose else width - 1
    other = width - 1 if transpose else padded.shape[0] - 1
    forward = d_along > 0
    abs_d = np.abs(d_along)
    # First line crossed, the cell entered there, and the spacing of crossings.
    first_line = np.where(forward, np.floor(g_along) + 1, np.ceil(g_along) - 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / abs_d
        t_first = np.abs(first_line - g_along) * inv
        k0 = np.floor(np.maximum(t_lo - t_first, 0.0) * abs_d)
    span = float(np.max((t_hi - t_lo) * abs_d, initial=0.0))
    count = max(int(np.ceil(span)), 0) + 2
    k = k0[:, None] + np.arange(count)
    with np.errstate(invalid="ignore"):
        t = t_first[:, None] + k * inv[:, None]
    ok = (t >= t_lo[:, None]) & (t <= t_hi[:, None])
    # Cell indices in the padded grid (+1), clamped onto its empty border.
    step = np.where(forward, 1.0, -1.0)
    first_cell = np.where(forward, first_line, first_line - 1) + 1.0
    along = np.minimum(np.maximum(first_cell[:, None] + step[:, None] * k, 0), limit)
    t_safe = np.where(ok, t, 0.0)
    across = np.floor(g_across[:, None] + t_safe * d_across[:, None]) + 1.0
    across = np.minimum(np.maximum(across, 0), other)
    if transpose:
        flat = along * width + across
    else:
        flat = across * width + along
    hit = np.take(padded.ravel(), flat.astype(np.intp))
    hit &= ok
    first = np.argmax(hit, axis=1)
    beam = np.arange(n)
    return np.where(hit[beam, first], t[beam, first], np.inf)


def clearance_cells(solid: np.ndarray, cap: int = 64) -> np.ndarray:
    """Chebyshev distance (cells) from each cell to the nearest solid cell, ≤ cap.

    0 on solid cells. A beam starting in a cell of clearance d cannot enter a
    solid cell before travelling d − 1 cells, so casting may start there.
    """
    dist = np.full(solid.shape, cap, dtype=np.int32)
    reached = solid.copy()
    dist[reached] = 0
    for d in range(1, cap):
        if reached.all() or not reached.any():
            break
        grown = reached.copy()
        grown[1:, :] |= reached[:-1, :]
        grown[:-1, :] |= reached[1:, :]
        wide = grown.copy()
        wide[:, 1:] |= grown[:, :-1]
        wide[:, :-1] |= grown[:, 1:]
        dist[wide & ~reached] = d
        reached = wide
    return dist


def cast_grid(
    solid: np.ndarray,
    resolution_m: float,
    x: np.ndarray,
    y: np.ndarray,
    angle: np.ndarray,
    max_range_m: float,
    padded: np.ndarray | None = None,
    near_window_cells: float = 60.0,
    clearance: np.ndarray | None = None,
) -> Hits:
    """Cast beams through a boolean grid (row 0 at y = 0, cell (0, 0) at the origin).

    Parameters
    ----------
    solid : (rows, cols) bool, True where a beam stops.
    resolution_m : cell size in metres.
    x, y : (N,) beam start points in the grid frame, metres.
    angle : (N,) beam directions in the grid frame, radians.
    max_range_m : beams are not followed beyond this distance.
    padded : ``np.pad(solid, 1)``, if the caller keeps one (saves a copy per call).
    near_window_cells : beams are first followed this far (cells), then the
        unresolved ones to the end; only a speed setting, the result is the same.
    clearance : ``clearance_cells(solid)``, if the caller keeps one: beams skip
        the free space around their start. Only speed; the result is the same.

    Cells outside the grid are empty. A beam starting in a solid cell reads 0.
    Every cell a beam enters is entered across a vertical or a horizontal grid
    line, so the first solid cell is the nearer of the first solid cell
    entered across each family of lines: no stepping, no missed corners.
    """
    gx = np.asarray(x, dtype=float) / resolution_m
    gy = np.asarray(y, dtype=float) / resolution_m
    angle = np.asarray(angle, dtype=float)
    dx = np.cos(angle)
    dy = np.sin(angle)
    max_t = max_range_m / resolution_m
    padded = np.pad(solid, 1) if padded is None else padded
    rows, cols = solid.shape
    sx = np.floor(gx).astype(np.intp)
    sy = np.floor(gy).astype(np.intp)
    start_in = (sx >= 0) & (sx < cols) & (sy >= 0) & (sy < rows)
    start_solid = np.zeros(gx.shape, dtype=bool)
    start_solid[start_in] = solid[sy[start_in], sx[start_in]]
    # Where each beam leaves the grid's box: no crossing beyond it can hit.
    with np.errstate(divide="ignore", invalid="ignore"):
        exit_x = np.where(dx > 0, (cols - gx) / dx, np.where(dx < 0, -gx / dx, np.inf))
        exit_y = np.where(dy > 0, (rows - gy) / dy, np.where(dy < 0, -gy / dy, np.inf))
    t_exit = np.minimum(np.minimum(exit_x, exit_y), max_t)
    t_lo = np.zeros(gx.shape)
    if clearance is not None:
        skip = np.zeros(gx.shape)
        skip[start_in] = np.maximum(clearance[sy[start_in], sx[start_in]] - 1, 0)
        t_lo = np.minimum(skip, t_exit)
    # Near window first, then the rest for the beams still unresolved: most
    # beams indoors stop within a few metres.
    t_x = np.full(gx.shape, np.inf)
    t_y = np.full(gx.shape, np.inf)
    todo = np.arange(gx.shape[0])
    for window in (near_window_cells, np.inf):
        todo = todo[t_lo[todo] < t_exit[todo]]
        if todo.size == 0:
            break
        lo = t_lo[todo]
        hi = np.minimum(lo + window, t_exit[todo])
        ax, ay, bx, by = gx[todo], gy[todo], dx[todo], dy[todo]
        t_x[todo] = _axis_hits(padded, ax, bx, ay, by, lo, hi, transpose=False)
        t_y[todo] = _axis_hits(padded, ay, by, ax, bx, lo, hi, transpose=True)
        t_lo[todo] = hi
        todo = todo[~(np.isfinite(t_x[todo]) | np.isfinite(t_y[todo]))]
    t_hit = np.minimum(t_x, t_y)
    cos_inc = np.where(t_x <= t_y, np.abs(dx), np.abs(dy))
    t_hit = np.where(start_solid, 0.0, t_hit)
    cos_inc = np.where(start_solid, 1.0, cos_inc)
    hit = np.isfinite(t_hit)
    return Hits(
        range_m=np.where(hit, t_hit * resolution_m, np.inf),
        cos_incidence=np.where(hit, cos_inc, 0.0),
    )


def cast_circles(
    x: np.ndarray,
    y: np.ndarray,
    angle: np.ndarray,
    cx: np.ndarray,
    cy: np.ndarray,
    radius_m: np.ndarray,
    max_range_m: float,
) -> Hits:
    """Cast N beams against M circles; centres may be (M,) or (N, M) (moving)."""
    n = np.asarray(x).shape[0]
    if np.asarray(radius_m).size == 0:
        return Hits.none(n)
    dx = np.cos(angle)[:, None]
    dy = np.sin(angle)[:, None]
    ox = np.asarray(x)[:, None] - cx
    oy = np.asarray(y)[:, None] - cy
    # |o + t d|² = r²  →  t² + 2 b t + c = 0 with b = o·d, c = |o|² − r².
    b = ox * dx + oy * dy
    c = ox * ox + oy * oy - radius_m * radius_m
    disc = b * b - c
    root = np.sqrt(np.maximum(disc, 0.0))
    t_near = -b - root
    t_far = -b + root
    t = np.where(t_near > 0.0, t_near, t_far)
    ok = (disc >= 0.0) & (t > 0.0) & (t <= max_range_m)
    t = np.where(ok, t, np.inf)
    j = np.argmin(t, axis=1)
    beam = np.arange(n)
    t_hit = t[beam, j]
    r = np.broadcast_to(radius_m, t.shape)[beam, j]
    with np.errstate(invalid="ignore"):
        hx = ox[beam, j] + t_hit * dx[:, 0]
        hy = oy[beam, j] + t_hit * dy[:, 0]
        cos_inc = np.abs(hx * dx[:, 0] + hy * dy[:, 0]) / r
    hit = np.isfinite(t_hit)
    return Hits(range_m=t_hit, cos_incidence=np.where(hit, cos_inc, 0.0))


def cast_boxes(
    x: np.ndarray,
    y: np.ndarray,
    angle: np.ndarray,
    cx: np.ndarray,
    cy: np.ndarray,
    yaw: np.ndarray,
    half_length_m: np.ndarray,
    half_width_m: np.ndarray,
    max_range_m: float,
) -> Hits:
    """Cast N beams against M oriented boxes; centres may be (M,) or (N, M)."""
    n = np.asarray(x).shape[0]
    if np.asarray(half_length_m).size == 0:
        return Hits.none(n)
    c = np.cos(yaw)
    s = np.sin(yaw)
    wx = np.asarray(x)[:, None] - cx
    wy = np.asarray(y)[:, None] - cy
    # Beam start and direction in each box's frame.
    ox = c * wx + s * wy
    oy = -s * wx + c * wy
    ax = np.cos(angle)[:, None]
    ay = np.sin(angle)[:, None]
    dx = c * ax + s * ay
    dy = -s * ax + c * ay
    with np.errstate(divide="ignore", invalid="ignore"):
        t1x = (-half_length_m - ox) / dx
        t2x = (half_length_m - ox) / dx
        t1y = (-half_width_m - oy) / dy
        t2y = (half_width_m - oy) / dy
    # A beam parallel to a slab is inside it for all t or for none.
    in_x = np.abs(ox) <= half_length_m
    in_y = np.abs(oy) <= half_width_m
    lo_x = np.where(dx == 0, np.where(in_x, -np.inf, np.inf), np.minimum(t1x, t2x))
    hi_x = np.where(dx == 0, np.where(in_x, np.inf, -np.inf), np.maximum(t1x, t2x))
    lo_y = np.where(dy == 0, np.where(in_y, -np.inf, np.inf), np.minimum(t1y, t2y))
    hi_y = np.where(dy == 0, np.where(in_y, np.inf, -np.inf), np.maximum(t1y, t2y))
    t_near = np.maximum(lo_x, lo_y)
    t_far = np.minimum(hi_x, hi_y)
    t = np.where(t_near > 0.0, t_near, t_far)
    near_is_x = lo_x >= lo_y
    far_is_x = hi_x <= hi_y
    via_x = np.where(t_near > 0.0, near_is_x, far_is_x)
    ok = (t_near <= t_far) & (t > 0.0) & (t <= max_range_m)
    t = np.where(ok, t, np.inf)
    j = np.argmin(t, axis=1)
    beam = np.arange(n)
    t_hit = t[beam, j]
    cos_inc = np.where(via_x[beam, j], np.abs(dx[beam, j]), np.abs(dy[beam, j]))
    hit = np.isfinite(t_hit)
    return Hits(range_m=t_hit, cos_incidence=np.where(hit, cos_inc, 0.0))
