"""Lidar scan odometry: sweeps matched to a keyframe, out poses in the filter's frame.

The role rf2o_laser_odometry plays beside robot_localization. Wheel slip is
invisible to the wheels and the gyro, but not to the walls: on the simulated
lab loop the wheels' velocities summed with the *true* heading still come
back 8–10 cm from the start (the slip of the rollers), while matching each
sweep to a keyframe drifts only when the keyframe is replaced.

A chain starts at a keyframe whose pose in the filter's world frame is the
filter's own estimate at its time (the ``anchor``). Each later sweep is
aligned to the keyframe (:func:`~.scan_keyframe.align`), starting from the
previous sweep's pose moved by the motion prior (the filter's twist), and
its pose in the world frame is the keyframe's composed with the match: a
pose measurement, which a filter fusing it needs no timing for beyond the
sweep's own stamp (a twist would carry the heading's error at its stamp into
every step). The keyframe is replaced after ``keyframe_distance_m`` /
``keyframe_angle_rad`` of motion or when the overlap falls, the new one
taking the matched pose and its covariance, so the chain's covariance grows
with each replacement as its error does. A degenerate match (a corridor's
axis) or no match at all ends the chain; the next starts at the filter's
estimate again.

Sweep times: stamps taken on arrival (the lidar's) repeat and jump under
load by whole revolutions, the head's period does not. With the period
known, a sweep's time is the previous one's plus a whole number of periods,
moved ``stamp_gain`` of the way to its stamp (a steady timeline that follows
the stamps over ~1/gain sweeps).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from enum import Enum

import msgspec
import numpy as np

from mecanav.se2 import compose

from ..config import ScanMatcherConfig
from .scan_keyframe import Keyframe, align, make_keyframe, rotation


class BodyTwist(msgspec.Struct, frozen=True, kw_only=True):
    """A planar body-frame twist: ``vx_m_s``, ``vy_m_s``, ``vyaw_rad_s``."""

    vx_m_s: float = 0.0
    vy_m_s: float = 0.0
    vyaw_rad_s: float = 0.0


def motion(twist: BodyTwist, dt_s: float) -> np.ndarray:
    """The pose (x, y, θ) a constant body twist reaches after ``dt_s`` (SE(2) exp)."""
    turn = twist.vyaw_rad_s * dt_s
    v = np.array([twist.vx_m_s, twist.vy_m_s]) * dt_s
    if abs(turn) > 1e-9:
        s, c = math.sin(turn), math.cos(turn)
        v = np.array([[s, c - 1.0], [1.0 - c, s]]) @ v / turn
    return np.array([v[0], v[1], turn])


class Sweep(msgspec.Struct, frozen=True, kw_only=True):
    """One revolution's returns as (m, 2) points in ``base_link`` at ``stamp_ns``.

    ``period_s`` is the head's revolution period when the lidar reports it
    (0: unknown, the stamps are taken as they come).
    """

    stamp_ns: int
    points: np.ndarray
    period_s: float = 0.0


class MatchStatus(Enum):
    """How one sweep came out."""

    MATCHED = "matched"
    CHAIN_START = "chain start"
    TOO_FEW_POINTS = "too few points"
    BAD_INTERVAL = "bad interval"
    NOT_CONVERGED = "not converged"
    POOR_FIT = "poor fit"


class ScanMatch(msgspec.Struct, frozen=True, kw_only=True):
    """One sweep's result at ``stamp_ns`` (the sweep's time on the timeline).

    When ``status`` is MATCHED, ``pose`` (x, y, yaw) is the base's pose in
    the filter's world frame and ``covariance`` (3, 3) its uncertainty
    (the keyframe's and the match's). Otherwise the covariance is NaN and
    ``pose`` the anchor a new chain starts from (NaN when none started).
    ``degenerate`` says a direction was unconstrained; ``rms_m``,
    ``inlier_fraction`` and ``iterations`` describe the alignment;
    ``new_keyframe`` that this sweep became the keyframe.
    """

    status: MatchStatus
    stamp_ns: int
    pose: np.ndarray
    covariance: np.ndarray
    degenerate: bool = False
    rms_m: float = math.nan
    inlier_fraction: float = 0.0
    iterations: int = 0
    new_keyframe: bool = False

    @property
    def ok(self) -> bool:
        return self.status is MatchStatus.MATCHED


_NO_COVARIANCE = np.full((3, 3), np.nan)
_NO_COVARIANCE.setflags(write=False)

Anchor = Callable[[int], np.ndarray]
"""The filter's pose (x, y, yaw) at a stamp: where a new chain starts."""


class ScanOdometry:
    """Sweep-to-keyframe matcher; feed sweeps in time order to :meth:`match`."""

    def __init__(self, config: ScanMatcherConfig) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        """End the chain: the next sweep starts a new one at the filter's pose."""
        self._keyframe: Keyframe | None = None
        self._key_pose = np.zeros(3)  # the keyframe's pose in the world frame
        self._key_covariance = np.zeros((3, 3))
        self._previous = np.zeros(3)  # the previous sweep's, in the keyframe's
        self._previous_ns = 0

    def match(self, sweep: Sweep, prior: BodyTwist, anchor: Anchor) -> ScanMatch:
        """Align ``sweep`` to the keyframe; ``prior`` is the base's twist."""
        cfg = self.config
        points = np.asarray(sweep.points, dtype=float).reshape(-1, 2)
        if points.shape[0] < cfg.min_points:
            return self._no_match(MatchStatus.TOO_FEW_POINTS, sweep.stamp_ns)
        if self._keyframe is None:
            return self._start(MatchStatus.CHAIN_START, points, sweep.stamp_ns, anchor)
        stamp_ns, dt_s = self._interval(sweep)
        if not dt_s > 0.0:
            return self._start(MatchStatus.BAD_INTERVAL, points, stamp_ns, anchor)
        guess = compose(self._previous, motion(prior, dt_s))
        fit = align(self._keyframe, points, guess, cfg)
        if not fit.converged:
            return self._start(MatchStatus.NOT_CONVERGED, points, stamp_ns, anchor)
        if fit.inlier_fraction < cfg.min_inlier_fraction or fit.rms_m > cfg.max_rms_m:
            return self._start(MatchStatus.POOR_FIT, points, stamp_ns, anchor)
        pose, covariance = self._in_world(fit.pose, fit.covariance)
        replace = (
            math.hypot(fit.pose[0], fit.pose[1]) > cfg.keyframe_distance_m
            or abs(fit.pose[2]) > cfg.keyframe_angle_rad
            or fit.inlier_fraction < cfg.keyframe_min_overlap
        )
        if fit.degenerate:
            # The keyframe's pose along the free direction would be the
            # prior's guess; the next chain starts at the filter's estimate.
            self._restart(points, stamp_ns, anchor(stamp_ns), np.zeros((3, 3)))
        elif replace:
            self._restart(points, stamp_ns, pose, covariance)
        else:
            self._previous, self._previous_ns = fit.pose, stamp_ns
        return ScanMatch(
            status=MatchStatus.MATCHED,
            stamp_ns=stamp_ns,
            pose=pose,
            covariance=covariance,
            degenerate=fit.degenerate,
            rms_m=fit.rms_m,
            inlier_fraction=fit.inlier_fraction,
            iterations=fit.iterations,
            new_keyframe=replace or fit.degenerate,
        )

    def _in_world(
        self, relative: np.ndarray, relative_covariance: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """keyframe ∘ relative, and its covariance to first order."""
        key = self._key_pose
        pose = compose(key, relative)
        # ∂(key ∘ rel)/∂key: the yaw swings the offset; ∂/∂rel: R(key yaw).
        offset = pose[:2] - key[:2]
        by_key = np.eye(3)
        by_key[:2, 2] = [-offset[1], offset[0]]
        by_relative = np.eye(3)
        by_relative[:2, :2] = rotation(float(key[2]))
        covariance = (
            by_key @ self._key_covariance @ by_key.T
            + self.config.covariance_scale
            * (by_relative @ relative_covariance @ by_relative.T)
        )
        return pose, 0.5 * (covariance + covariance.T)

    def _interval(self, sweep: Sweep) -> tuple[int, float]:
        """This sweep's time on the steady timeline, and the time since the last."""
        measured_s = (sweep.stamp_ns - self._previous_ns) * 1e-9
        if not sweep.period_s > 0.0:
            return sweep.stamp_ns, measured_s
        periods = max(1, round(measured_s / sweep.period_s))
        dt_s = periods * sweep.period_s
        predicted_ns = self._previous_ns + round(dt_s * 1e9)
        jitter_ns = sweep.stamp_ns - predicted_ns
        stamp_ns = predicted_ns + round(self.config.stamp_gain * jitter_ns)
        return stamp_ns, (stamp_ns - self._previous_ns) * 1e-9

    def _start(
        self, status: MatchStatus, points: np.ndarray, stamp_ns: int, anchor: Anchor
    ) -> ScanMatch:
        pose = np.asarray(anchor(stamp_ns), dtype=float)
        self._restart(points, stamp_ns, pose, np.zeros((3, 3)))
        return ScanMatch(
            status=status,
            stamp_ns=stamp_ns,
            pose=pose,
            covariance=_NO_COVARIANCE,
            new_keyframe=True,
        )

    def _no_match(self, status: MatchStatus, stamp_ns: int) -> ScanMatch:
        return ScanMatch(
            status=status,
            stamp_ns=stamp_ns,
            pose=np.full(3, np.nan),
            covariance=_NO_COVARIANCE,
        )

    def _restart(
        self,
        points: np.ndarray,
        stamp_ns: int,
        pose: np.ndarray,
        covariance: np.ndarray,
    ) -> None:
        self._keyframe = make_keyframe(points, self.config)
        self._key_pose = np.asarray(pose, dtype=float).copy()
        self._key_covariance = np.asarray(covariance, dtype=float).copy()
        self._previous = np.zeros(3)
        self._previous_ns = stamp_ns
