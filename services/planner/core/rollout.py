"""Constant-velocity rollouts of the holonomic base and their footprint costs."""

from __future__ import annotations

import numpy as np

from mecanav.se2 import Pose2

from .costmap import INSCRIBED, LETHAL, NO_INFORMATION, Costmap


def rollout(pose: Pose2, commands: np.ndarray, times_s: np.ndarray) -> np.ndarray:
    """Poses (S, T, 3) reached holding each body-frame command (S, 3) for ``times_s``.

    Exact SE(2) integration: with body velocity v = (vx, vy) and yaw rate ω,
    p(t) = p0 + R(θ0) · [[sin ωt, −(1 − cos ωt)], [1 − cos ωt, sin ωt]] / ω · v,
    θ(t) = θ0 + ωt (the ω → 0 limit is p0 + R(θ0) v t).
    """
    vx = commands[:, 0:1]
    vy = commands[:, 1:2]
    wz = commands[:, 2:3]
    t = times_s[None, :]
    wt = wz * t
    small = np.abs(wz) < 1e-9
    safe_w = np.where(small, 1.0, wz)
    s = np.where(small, t, np.sin(wt) / safe_w)
    c = np.where(small, 0.0, (1.0 - np.cos(wt)) / safe_w)
    bx = s * vx - c * vy
    by = c * vx + s * vy
    cos0, sin0 = np.cos(pose.yaw), np.sin(pose.yaw)
    out = np.empty(wt.shape + (3,))
    out[..., 0] = pose.x + cos0 * bx - sin0 * by
    out[..., 1] = pose.y + sin0 * bx + cos0 * by
    out[..., 2] = pose.yaw + wt
    return out


def footprint_costs(
    costmap: Costmap, poses: np.ndarray, outline: np.ndarray
) -> np.ndarray:
    """Costs (..., P + 1) under the footprint outline (P, 2) and centre at each pose."""
    points = np.vstack((outline, np.zeros((1, 2))))
    cos_y = np.cos(poses[..., 2:3])
    sin_y = np.sin(poses[..., 2:3])
    px = poses[..., 0:1] + cos_y * points[:, 0] - sin_y * points[:, 1]
    py = poses[..., 1:2] + sin_y * points[:, 0] + cos_y * points[:, 1]
    return costmap.cost_at(px, py)


def _centre_verdicts(
    costmap: Costmap, poses: np.ndarray, clear_below: int, centre: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """Per pose: hit on its centre cost alone, and unsure (outline to check).

    A centre on an unknown cell is a hit: the outline check would find the
    unknown centre point among its own.
    """
    if centre is None:
        centre = costmap.cost_at(poses[..., 0], poses[..., 1])
    hit = centre >= INSCRIBED  # inscribed, lethal or unknown
    return hit, (centre >= clear_below) & ~hit


def _outline_hits(costmap: Costmap, poses: np.ndarray, outline: np.ndarray):
    edge = footprint_costs(costmap, poses, outline)
    return ((edge == LETHAL) | (edge == NO_INFORMATION)).any(axis=-1)


def collides(
    costmap: Costmap,
    poses: np.ndarray,
    outline: np.ndarray,
    clear_below: int,
    centre: np.ndarray | None = None,
) -> np.ndarray:
    """Whether the footprint at each pose (..., 3) meets a lethal or unknown cell.

    costmap_2d's shortcut: a centre cost of 253 or more (a lethal cell within
    the inscribed radius) collides whatever the outline; a centre cost below
    ``clear_below`` (the inflated cost just beyond the circumscribed radius plus
    a cell diagonal) cannot; only the poses between are checked along the outline.
    ``centre`` may pass the centre costs when the caller has them.
    """
    hit, unsure = _centre_verdicts(costmap, poses, clear_below, centre)
    if unsure.any():
        hit[unsure] = _outline_hits(costmap, poses[unsure], outline)
    return hit


def clear_rollouts(
    costmap: Costmap,
    poses: np.ndarray,
    outline: np.ndarray,
    clear_below: int,
    centre: np.ndarray | None = None,
    steps_per_pass: int = 5,
) -> np.ndarray:
    """Per rollout (S, T, 3): does no pose of it collide? (``~collides().any(1)``)

    The same verdicts for less work: a rollout whose centre costs already hit
    is out without an outline check, and the outline is checked a few steps
    at a time from the start, so a rollout is dropped at its first contact.
    """
    hit, unsure = _centre_verdicts(costmap, poses, clear_below, centre)
    clear = ~np.any(hit, axis=1)
    for t0 in range(0, poses.shape[1], steps_per_pass):
        block = unsure[:, t0 : t0 + steps_per_pass] & clear[:, None]
        rollouts, steps = np.nonzero(block)
        if rollouts.size:
            contact = _outline_hits(costmap, poses[rollouts, t0 + steps], outline)
            clear[rollouts[contact]] = False
    return clear
