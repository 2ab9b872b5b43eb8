"""Scan-to-grid matching: exhaustive correlative search and Gauss-Newton refinement.

Refinement is hector_mapping's (Kohlbrecher et al., "A flexible and scalable
SLAM system with full 3D motion estimation", SSRR 2011, §IV.A-B): minimise
``Σ (1 - M(S_i(ξ)))²`` over the pose ``ξ`` where ``M`` is the bilinearly
interpolated occupancy probability and ``S_i`` the i-th beam endpoint, with a
Gauss-Newton step ``Δξ = H⁻¹ Σ ∇M ∂S/∂ξ (1 - M)``. A weak quadratic prior
towards the starting pose (Cartographer's translation / rotation weights) keeps
the step defined in corridors where the scan alone does not fix the pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from services.slam.core.grid import ProbabilityGrid


@dataclass(frozen=True, slots=True)
class Match:
    """A matched pose in the grid's frame and its score (mean probability, 0..1)."""

    pose: np.ndarray
    score: float


def bilinear(
    prob: np.ndarray, uv: np.ndarray, outside: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interpolated probability and its gradient (per cell) at cell coordinates.

    ``uv[:, 0]`` is the column, ``uv[:, 1]`` the row, integers at cell centres.
    Points outside the grid read ``outside`` with zero gradient.
    """
    rows, cols = prob.shape
    j0 = np.floor(uv[:, 0])
    i0 = np.floor(uv[:, 1])
    fu = uv[:, 0] - j0
    fv = uv[:, 1] - i0
    j0 = j0.astype(np.int64)
    i0 = i0.astype(np.int64)
    inside = (j0 >= 0) & (j0 < cols - 1) & (i0 >= 0) & (i0 < rows - 1)
    j0 = np.where(inside, j0, 0)
    i0 = np.where(inside, i0, 0)
    m00 = prob[i0, j0]
    m01 = prob[i0, j0 + 1]
    m10 = prob[i0 + 1, j0]
    m11 = prob[i0 + 1, j0 + 1]
    value = (1.0 - fv) * ((1.0 - fu) * m00 + fu * m01) + fv * (
        (1.0 - fu) * m10 + fu * m11
    )
    du = (1.0 - fv) * (m01 - m00) + fv * (m11 - m10)
    dv = (1.0 - fu) * (m10 - m00) + fu * (m11 - m01)
    value = np.where(inside, value, outside)
    du = np.where(inside, du, 0.0)
    dv = np.where(inside, dv, 0.0)
    return value, du, dv


def score(grid: ProbabilityGrid, points: np.ndarray, pose: np.ndarray) -> float:
    """Mean interpolated probability under the scan's points at ``pose``."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    world = points @ np.array([[c, s], [-s, c]]) + pose[:2]
    value, _, _ = bilinear(grid.prob, grid.to_cells(world), grid.update.unknown_prob)
    return float(value.mean())


def refine(
    grid: ProbabilityGrid,
    points: np.ndarray,
    start: np.ndarray,
    iterations: int,
    translation_weight: float,
    rotation_weight: float,
    prior: np.ndarray | None = None,
) -> Match:
    """Gauss-Newton on the interpolated grid from ``start`` (x, y, yaw in the
    grid's frame); ``points`` are (N, 2) scan endpoints in the scan's frame, m.
    The weights pull towards ``prior`` (default ``start``)."""
    pose = np.array(start, dtype=np.float64)
    anchor = pose.copy() if prior is None else np.asarray(prior, dtype=np.float64)
    n = max(len(points), 1)
    inv_res = 1.0 / grid.resolution_m
    prior_w = np.array(
        [translation_weight**2, translation_weight**2, rotation_weight**2]
    )
    px = points[:, 0]
    py = points[:, 1]
    for _ in range(iterations):
        c, s = math.cos(pose[2]), math.sin(pose[2])
        wx = c * px - s * py + pose[0]
        wy = s * px + c * py + pose[1]
        uv = grid.to_cells(np.column_stack([wx, wy]))
        value, du, dv = bilinear(grid.prob, uv, grid.update.unknown_prob)
        r = 1.0 - value
        gx = du * inv_res
        gy = dv * inv_res
        # ∂S/∂θ = (-s px - c py, c px - s py); J = ∇M · ∂S/∂ξ
        gth = gx * (-s * px - c * py) + gy * (c * px - s * py)
        jac = np.column_stack([gx, gy, gth])
        h = jac.T @ jac / n + np.diag(prior_w)
        diff = pose - anchor
        diff[2] = (diff[2] + math.pi) % (2.0 * math.pi) - math.pi
        g = jac.T @ r / n - prior_w * diff
        try:
            step = np.linalg.solve(h, g)
        except np.linalg.LinAlgError:
            break
        pose = pose + step
        if abs(step[0]) + abs(step[1]) < 1e-4 and abs(step[2]) < 1e-4:
            break
    return Match(pose=pose, score=score(grid, points, pose))


def correlative(
    grid: ProbabilityGrid,
    points: np.ndarray,
    center: np.ndarray,
    window_m: float,
    window_rad: float,
    angle_step_rad: float,
    translation_cost: float = 0.0,
    rotation_cost: float = 0.0,
    max_lookups: int = 4_000_000,
) -> Match:
    """Exhaustive search over whole-cell offsets and ``angle_step_rad`` rotations
    within the window around ``center``; scores by nearest-cell probability.

    Each score is weighted by ``exp(-(translation_cost |Δt|² + rotation_cost
    Δθ²))`` (Cartographer's real-time matcher): where the scan cannot tell
    poses apart, as along a corridor, the one nearest the prediction wins
    instead of the first in the search order. Grid cells are read at most
    ``max_lookups`` at a time (memory), which does not change the result.
    """
    res = grid.resolution_m
    w = int(round(window_m / res))
    k = int(round(window_rad / angle_step_rad))
    angles = center[2] + np.arange(-k, k + 1) * angle_step_rad
    offsets = np.arange(-w, w + 1)
    c = np.cos(angles)[:, None]
    s = np.sin(angles)[:, None]
    wx = c * points[:, 0] - s * points[:, 1] + center[0]
    wy = s * points[:, 0] + c * points[:, 1] + center[1]
    col = np.rint((wx - grid.origin[0]) / res - 0.5).astype(np.int64)
    row = np.rint((wy - grid.origin[1]) / res - 0.5).astype(np.int64)
    rows, cols = grid.shape
    dy_grid, dx_grid = np.meshgrid(offsets, offsets, indexing="ij")
    dy = dy_grid.reshape(-1)
    dx = dx_grid.reshape(-1)
    # Points whose whole window lies inside the grid are looked up by flat
    # index; the rest (rare: the grid spans the sensor range) read unknown.
    inside = (row >= w) & (row < rows - w) & (col >= w) & (col < cols - w)
    base = np.where(inside, row * cols + col, w * cols + w)
    shift = (dy * cols + dx)[None, :, None]
    prob = grid.prob.reshape(-1)
    n_pts = max(points.shape[0], 1)
    outside = (~inside).sum(axis=1)[:, None] * grid.update.unknown_prob
    sums = []
    # A few angles at a time: a wide window (an odometry jump) must not
    # build an angles x offsets x points array that does not fit in memory.
    step = max(1, max_lookups // max(len(dx) * points.shape[0], 1))
    for a0 in range(0, len(angles), step):
        part = slice(a0, a0 + step)
        vals = prob[base[part, None, :] + shift]
        sums.append(np.where(inside[part, None, :], vals, 0.0).sum(axis=2))
    in_vals = np.concatenate(sums)
    scores = (in_vals + outside) / n_pts
    d_ang = (angles - center[2])[:, None]
    d_xy2 = ((dx**2 + dy**2) * res**2)[None, :]
    scores = scores * np.exp(-(translation_cost * d_xy2 + rotation_cost * d_ang**2))
    best = np.unravel_index(int(np.argmax(scores)), scores.shape)
    pose = np.array(
        [
            center[0] + dx[best[1]] * res,
            center[1] + dy[best[1]] * res,
            angles[best[0]],
        ]
    )
    return Match(pose=pose, score=float(scores[best]))
