"""Laser sensor models: amcl's likelihood field and beam model, over all particles."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from mecanav.se2 import Pose2, compose

from .gridmap import LocalizationMap
from .raycast import cast_rays
from .scan import SelectedBeams

if TYPE_CHECKING:
    from services.amcl.config import LaserConfig


def combine(pz: np.ndarray, how: str) -> np.ndarray:
    """Per-particle log-likelihood from per-beam ``pz`` (N×B, or its table form).

    ``"log_sum"``: ``log Π pz = Σ log pz``, the product of table 6.3 of
    Probabilistic Robotics (Nav2's ``likelihood_field_prob``).
    ``"cubes"``: ``log(1 + Σ pz³)``, amcl's ad-hoc sum of cubes.
    """
    if how == "log_sum":
        return np.log(pz).sum(axis=1)
    return np.log1p((pz**3).sum(axis=1))


class LikelihoodField:
    """The ``likelihood_field`` model (Probabilistic Robotics table 6.3).

    Per beam ending at distance ``d`` from the nearest obstacle (capped at
    ``likelihood_max_dist``; off the map reads the cap),
    ``pz = z_hit·exp(-d²/(2σ²)) + z_rand/range_max``, as amcl. SelectedBeams without
    a return are skipped. SelectedBeams combine by ``LaserConfig.combine``: the
    default ``log_sum`` multiplies them like the textbook; ``cubes`` is amcl's
    ``1 + Σ pz³``, which on the synthetic lab tracks about three times worse
    (its weights hardly separate a pose from one 0.2 m away). The per-cell
    term (``log pz`` or ``pz³``) is tabulated once per ``range_max``, so an
    update is one table lookup per particle × beam.
    """

    def __init__(self, grid: LocalizationMap, cfg: LaserConfig) -> None:
        self._grid = grid
        d = grid.obstacle_dist_m.astype(np.float64)
        self._hit = cfg.z_hit * np.exp(-(d * d) / (2.0 * cfg.sigma_hit**2))
        self._z_rand = cfg.z_rand
        self._combine = cfg.combine
        self._tables: dict[float, np.ndarray] = {}

    def table(self, range_max_m: float) -> np.ndarray:
        """``log pz`` (``log_sum``) or ``pz³`` (``cubes``) per padded cell."""
        t = self._tables.get(range_max_m)
        if t is None:
            pz = self._hit + self._z_rand / range_max_m
            t = np.log(pz) if self._combine == "log_sum" else pz**3
            t = t.astype(np.float32)
            self._tables = {range_max_m: t}
        return t

    def log_likelihood(self, particles: np.ndarray, beams: SelectedBeams) -> np.ndarray:
        """Log-likelihood (N,) of the scan from each particle pose (N×3, map)."""
        grid = self._grid
        rows, cols = grid.shape
        res = grid.resolution_m
        # float32 and flat indices: this is the filter's hot loop (N × B).
        ex = (beams.end_x_m[beams.is_return] / res).astype(np.float32)
        ey = (beams.end_y_m[beams.is_return] / res).astype(np.float32)
        u0, v0 = grid.to_grid(particles[:, 0], particles[:, 1])
        a = grid.grid_yaw(particles[:, 2])
        c = np.cos(a).astype(np.float32)[:, None]
        s = np.sin(a).astype(np.float32)[:, None]
        # +1 for the padded border; truncation equals floor once clipped at 0.
        u = (u0 + 1.0).astype(np.float32)[:, None] + (c * ex - s * ey)
        v = (v0 + 1.0).astype(np.float32)[:, None] + (s * ex + c * ey)
        col = np.clip(u, 0, cols + 1).astype(np.intp)
        row = np.clip(v, 0, rows + 1).astype(np.intp)
        row *= cols + 2
        row += col
        terms = np.take(self.table(beams.range_max_m).ravel(), row)
        total = terms.sum(axis=1, dtype=np.float64)
        return total if self._combine == "log_sum" else np.log1p(total)

    def beam_count(self, beams: SelectedBeams) -> int:
        """SelectedBeams that enter the likelihood (returns only)."""
        return int(beams.is_return.sum())


class BeamModel:
    """The ``beam`` model (Probabilistic Robotics table 6.1, amcl's terms).

    With ``z = r_obs - r_map`` and ``r_map`` ray-cast from the particle,
    ``pz = z_hit·exp(-z²/(2σ²)) + [z<0]·z_short·λ·exp(-λ·r_obs)
    + [r_obs = r_max]·z_max + [r_obs < r_max]·z_rand/r_max``, combined by
    ``LaserConfig.combine`` like :class:`LikelihoodField`.
    """

    def __init__(self, grid: LocalizationMap, cfg: LaserConfig) -> None:
        self._grid = grid
        self._cfg = cfg

    def log_likelihood(self, particles: np.ndarray, beams: SelectedBeams) -> np.ndarray:
        """Log-likelihood (N,) of the scan from each particle pose (N×3, map)."""
        cfg = self._cfg
        laser = compose(particles, beams.mount.as_array())
        ray_yaw = laser[:, 2:3] + beams.bearing_rad[None, :]
        expected = cast_rays(
            self._grid, laser[:, 0:1], laser[:, 1:2], ray_yaw, beams.range_max_m
        )
        r = beams.range_m[None, :]
        z = r - expected
        pz = cfg.z_hit * np.exp(-(z * z) / (2.0 * cfg.sigma_hit**2))
        short = cfg.z_short * cfg.lambda_short * np.exp(-cfg.lambda_short * r)
        pz = pz + np.where(z < 0.0, short, 0.0)
        is_max = ~beams.is_return[None, :]
        pz = pz + np.where(is_max, cfg.z_max, cfg.z_rand / beams.range_max_m)
        return combine(pz, cfg.combine)

    def beam_count(self, beams: SelectedBeams) -> int:
        """SelectedBeams that enter the likelihood (all of them, max-range included)."""
        return int(beams.range_m.size)


def hit_fraction(
    grid: LocalizationMap, pose: Pose2, beams: SelectedBeams, hit_dist_m: float
) -> float:
    """Share of the scan's returns the map explains, seen from one pose.

    A return is explained when it ends within ``hit_dist_m`` of a mapped
    obstacle, or short of the first blocked cell on its way (something not
    on the map stands in front: a chair, a person). What the map cannot
    explain is a beam that passed a wall to end beyond it — the signature of
    a wrong pose. 0 when the scan has no return.
    """
    n = int(beams.is_return.sum())
    if n == 0:
        return 0.0
    ex = beams.end_x_m[beams.is_return]
    ey = beams.end_y_m[beams.is_return]
    c, s = np.cos(pose.yaw), np.sin(pose.yaw)
    d = grid.distance_at(pose.x + c * ex - s * ey, pose.y + s * ex + c * ey)
    miss = d > hit_dist_m
    if not miss.any():
        return 1.0
    # A miss sees through a wall when a blocked cell lies on its way, more
    # than hit_dist_m before its end: walk the misses (few, when the pose is
    # right) in half-cell steps.
    laser = pose.compose(beams.mount)
    a = laser.yaw + beams.bearing_rad[beams.is_return][miss]
    reach = beams.range_m[beams.is_return][miss] - hit_dist_m
    t = np.arange(0.0, max(float(reach.max()), 0.0), 0.5 * grid.resolution_m)
    u, v = grid.to_grid(
        laser.x + np.cos(a)[:, None] * t[None, :],
        laser.y + np.sin(a)[:, None] * t[None, :],
    )
    rows, cols = grid.shape
    row = np.clip(np.floor(v).astype(np.intp), 0, rows - 1)
    col = np.clip(np.floor(u).astype(np.intp), 0, cols - 1)
    on_way = grid.blocked[row, col] & (t[None, :] < reach[:, None])
    short = ~on_way.any(axis=1)
    return 1.0 - float((~short).sum()) / n
