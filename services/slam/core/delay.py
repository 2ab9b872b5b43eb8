"""How late the odometry's stamps are against the scans', from the turns.

A robot's odometry and its laser are stamped by different clocks, drivers and
queues; a constant offset between them is common and costs a turning robot
``ω · offset`` of heading on every scan (a 0.15 s offset at 0.5 rad/s is 4°).
The scans measure the turn themselves, so the offset can be read from how
the matched heading steps disagree with the odometry's.

Model: the odometry looked up at ``t + τ̂`` holds the true heading ``Y`` at
``t + τ̂ − d``, where ``d`` is the odometry's delay. Over the step between
scans ``k−1`` and ``k``, to first order in ``δ = d − τ̂``::

    Δθ_odom,k ≈ Δθ_k − δ · (ω(t_k) − ω(t_{k−1}))

so the residual ``r_k = Δθ_scan,k − Δθ_odom,k`` is ``δ · a_k`` with
``a_k = ω(t_k) − ω(t_{k−1})`` (the odometry's own rate by central
differences, so a sample is taken one scan late).
Each sample remembers the ``τ̂`` it was looked up with, so
``r_k + τ̂_k a_k = d · a_k`` holds across changes of the estimate, and ``d``
is a robust least-squares slope through the window. Only changes of turn
rate inform it; while the robot drives straight the estimate stands.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from services.slam.config import OdometryConfig


@dataclass(frozen=True, slots=True)
class DelayEstimate:
    """The fitted delay ``delay_s`` (odometry stamps late by this), its
    standard error ``std_s``, and the samples and excitation behind it."""

    delay_s: float
    std_s: float
    samples: int
    excitation: float


class OdometryDelay:
    """Fits the odometry's delay online from heading steps of scans and odometry.

    Call :meth:`add` once per scan mapped with odometry; read
    :attr:`offset_ns` (where to look the odometry up, relative to the scan
    stamp) before the next scan.
    """

    def __init__(self, cfg: OdometryConfig) -> None:
        self.cfg = cfg
        self.offset_ns = 0
        self.estimate: DelayEstimate | None = None
        # The last four scans: (stamp s, odometry heading unwrapped, matched
        # heading step to this scan, offset it was looked up with s).
        self._recent: deque[tuple[float, float, float, float]] = deque(maxlen=4)
        self._x: deque[float] = deque(maxlen=cfg.delay_window_scans)
        self._y: deque[float] = deque(maxlen=cfg.delay_window_scans)
        self._since_fit = 0

    def forget_chain(self) -> None:
        """A scan without odometry (or a gap): the next step starts afresh."""
        self._recent.clear()

    def add(self, stamp_ns: int, odom_yaw: float, scan_step_yaw: float) -> None:
        """One scan: the odometry heading looked up at ``stamp + offset_ns``
        and the matched heading change since the previous scan, radians."""
        t = stamp_ns * 1e-9
        if self._recent:
            t_prev, yaw_prev, _, _ = self._recent[-1]
            if t - t_prev > self.cfg.delay_max_gap_s:
                self._recent.clear()
            else:
                odom_yaw = yaw_prev + math.remainder(odom_yaw - yaw_prev, math.tau)
        self._recent.append((t, odom_yaw, scan_step_yaw, self.offset_ns * 1e-9))
        if len(self._recent) == 4:
            self._sample()

    def _sample(self) -> None:
        """The step between the middle two of four scans, now that the
        rates at both its ends are known (central differences)."""
        (t0, y0, _, _), (t1, y1, _, _), (t2, y2, step, used), (t3, y3, _, _) = (
            self._recent
        )
        a = (y3 - y1) / (t3 - t1) - (y2 - y0) / (t2 - t0)  # ω(t2) − ω(t1)
        r = math.remainder(step - (y2 - y1), math.tau)
        if abs(r) > self.cfg.delay_max_residual_rad:
            return  # a slip or a failed match, not a timing error
        self._x.append(a)
        self._y.append(r + used * a)
        self._since_fit += 1
        if self._since_fit >= self.cfg.delay_fit_every_scans:
            self._since_fit = 0
            self._fit()

    def _fit(self) -> None:
        x = np.fromiter(self._x, float)
        y = np.fromiter(self._y, float)
        keep = np.ones(len(x), dtype=bool)
        d = 0.0
        for _ in range(3):  # least squares, then twice without the outliers
            sxx = float(np.dot(x[keep], x[keep]))
            if sxx <= 0.0:
                return
            d = float(np.dot(x[keep], y[keep])) / sxx
            res = y - d * x
            mad = float(np.median(np.abs(res[keep]))) * 1.4826
            keep = np.abs(res) <= 3.0 * max(mad, 1e-6)
        sxx = float(np.dot(x[keep], x[keep]))
        dof = max(int(keep.sum()) - 1, 1)
        sigma = math.sqrt(float(np.dot(res[keep], res[keep])) / dof)
        self.estimate = DelayEstimate(
            delay_s=d,
            std_s=sigma / math.sqrt(sxx),
            samples=int(keep.sum()),
            excitation=sxx,
        )
        cfg = self.cfg
        if (
            self.estimate.std_s <= cfg.delay_max_std_s
            and self.estimate.samples >= cfg.delay_min_samples
        ):
            limit = cfg.max_delay_s
            self.offset_ns = round(max(-limit, min(limit, d)) * 1e9)
