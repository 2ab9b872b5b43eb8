"""A keyframe of lidar points and the point-to-line ICP that aligns a sweep to it.

:func:`make_keyframe` keeps the points whose neighbourhood is a line (the
principal axes of its scatter) as that line: its centroid and normal.
:func:`align` finds the pose of a sweep in the keyframe's frame by
Gauss–Newton on the point-to-line residuals ``n·(R·p + t − c)`` (Censi's
PL-ICP residual, each point paired with the nearest line by its centroid
through a k-d tree), Huber-weighted. Measuring to the line's centroid, not
to a keyframe point, averages the keyframe's own range noise over the
neighbourhood: with the simulated lidar's noise (1 cm + 0.2 % of the
range) a match's error in a 5 × 3 m room fell from 3.3 mm / 1.6 mrad to
1.6 mm / 1.0 mrad (with twelve neighbours, not six). Its
covariance is the Hessian's, ``σ²·H⁻¹``, with σ² the weighted residual
variance (floored at the lidar's range noise); a direction of ``H`` with
too little information per point (a corridor's axis, a single wall) is not
solved for — it keeps the starting guess — and is reported degenerate with
a large variance, so a filter learns nothing along it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import msgspec
import numpy as np
from scipy.spatial import cKDTree

from ..config import ScanMatcherConfig


def rotation(angle_rad: float) -> np.ndarray:
    """The 2 × 2 rotation by ``angle_rad``."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True, slots=True)
class Keyframe:
    """The keyframe's lines: centroids (``points``), unit normals, and a tree."""

    points: np.ndarray
    normals: np.ndarray
    tree: cKDTree


def make_keyframe(points: np.ndarray, cfg: ScanMatcherConfig) -> Keyframe:
    """The keyframe of ``points`` (m, 2): the lines through their neighbourhoods.

    The neighbourhood is a point's ``normal_neighbours`` nearest points
    within ``normal_radius_m`` (itself included, at least 3); it is a line
    when the scatter's minor axis is at most ``max_line_spread`` of its
    major one, kept as its centroid with that minor axis as the normal.
    """
    kept, normals = np.empty((0, 2)), np.empty((0, 2))
    count = points.shape[0]
    if count >= 3:
        distances, index = cKDTree(points).query(
            points,
            k=min(cfg.normal_neighbours, count),
            distance_upper_bound=cfg.normal_radius_m,
        )
        valid = np.isfinite(distances)
        near = points[np.where(valid, index, 0)]
        weight = valid[..., None].astype(float)
        n = valid.sum(axis=1)
        mean = (near * weight).sum(axis=1) / n[:, None]
        centred = (near - mean[:, None, :]) * weight
        scatter = np.einsum("nki,nkj->nij", centred, centred) / n[:, None, None]
        eigenvalues, eigenvectors = np.linalg.eigh(scatter)
        with np.errstate(invalid="ignore", divide="ignore"):
            spread = np.sqrt(np.maximum(eigenvalues[:, 0], 0.0) / eigenvalues[:, 1])
        line = (n >= 3) & (eigenvalues[:, 1] > 0.0) & (spread <= cfg.max_line_spread)
        kept, normals = mean[line].copy(), eigenvectors[line, :, 0].copy()
    tree = cKDTree(kept if len(kept) else np.zeros((1, 2)))
    return Keyframe(points=kept, normals=normals, tree=tree)


class Alignment(msgspec.Struct, frozen=True, kw_only=True):
    """A sweep's pose (x, y, θ) in the keyframe's frame and its 3 × 3 covariance.

    ``rms_m`` is the Huber-weighted residual, ``inlier_fraction`` the share
    of the sweep's points paired with a keyframe line; ``degenerate`` says a
    direction was not solved for.
    """

    pose: np.ndarray
    covariance: np.ndarray
    degenerate: bool
    rms_m: float
    inlier_fraction: float
    iterations: int
    converged: bool


def align(
    key: Keyframe, points: np.ndarray, guess: np.ndarray, cfg: ScanMatcherConfig
) -> Alignment:
    """Point-to-line ICP of ``points`` (m, 2) onto ``key``, from ``guess``."""
    pose = np.asarray(guess, dtype=float).copy()
    count = points.shape[0]
    iterations, rms, inliers, converged = 0, math.inf, 0, False
    degenerate = np.zeros(3, dtype=bool)
    eigenvalues, eigenvectors = np.ones(3), np.eye(3)
    sigma2 = cfg.range_sigma_m**2
    while key.points.shape[0] >= cfg.min_points and iterations < cfg.max_iterations:
        iterations += 1
        moved = points @ rotation(float(pose[2])).T + pose[:2]
        distances, index = key.tree.query(
            moved, distance_upper_bound=cfg.max_correspondence_m
        )
        paired = np.isfinite(distances)
        inliers = int(paired.sum())
        if inliers < cfg.min_points:
            break
        p, q = moved[paired], key.points[index[paired]]
        n = key.normals[index[paired]]
        residual = np.einsum("ij,ij->i", n, p - q)
        weight = cfg.huber_m / np.maximum(np.abs(residual), cfg.huber_m)
        lever = p - pose[:2]
        jac = np.column_stack(
            [n[:, 0], n[:, 1], n[:, 1] * lever[:, 0] - n[:, 0] * lever[:, 1]]
        )
        hessian = (jac * weight[:, None]).T @ jac
        gradient = (jac * weight[:, None]).T @ residual
        total = float(weight.sum())
        squares = float((weight * residual**2).sum())
        rms = math.sqrt(squares / total)
        sigma2 = max(squares / max(total - 3.0, 1.0), cfg.range_sigma_m**2)
        eigenvalues, eigenvectors = np.linalg.eigh(hessian)
        degenerate = eigenvalues < cfg.degenerate_eigenvalue * total
        inverse = np.where(degenerate, 0.0, 1.0 / np.maximum(eigenvalues, 1e-300))
        step = -(eigenvectors * inverse) @ (eigenvectors.T @ gradient)
        pose = pose + step
        if math.hypot(step[0], step[1]) < cfg.converged_m and (
            abs(step[2]) < cfg.converged_rad
        ):
            converged = True
            break
    variances = np.where(
        degenerate,
        cfg.degenerate_variance_m2,
        sigma2 / np.maximum(eigenvalues, 1e-300),
    )
    return Alignment(
        pose=pose,
        covariance=(eigenvectors * variances) @ eigenvectors.T,
        degenerate=bool(degenerate.any()),
        rms_m=rms,
        inlier_fraction=inliers / count if count else 0.0,
        iterations=iterations,
        converged=converged,
    )
