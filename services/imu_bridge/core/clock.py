"""Device clock → robot clock: an online offset and drift estimate robust to jitter.

Written for the phone's sample stamps; base_driver maps the Due's
``micros()`` with it too.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class ClockParams:
    """Windows of the estimator (seconds of phone time).

    Attributes
    ----------
    bucket_s : each bucket keeps the pair with the smallest observed offset,
        i.e. the least network delay (the minimum-delay filter).
    window_s : buckets older than this are forgotten; the drift is the
        least-squares line through the bucket minima of the window.
    jump_s : a phone stamp that goes backwards or jumps further than this
        (app restarted, phone rebooted) restarts the estimate.
    min_span_s : the drift is fitted once the bucket minima span this long;
        before, it is 0 and the offset the smallest minimum (two buckets a
        second apart would turn a millisecond of jitter into 1000 ppm).
    max_drift_ppm : the fitted drift is held within ± this; quartz clocks
        (phones, the Due's) keep well inside ±100 ppm, so more is noise.
    """

    bucket_s: float = 1.0
    window_s: float = 30.0
    jump_s: float = 5.0
    min_span_s: float = 10.0
    max_drift_ppm: float = 500.0


@dataclass(frozen=True, slots=True)
class ClockEstimate:
    """robot_ns ≈ phone_ns + offset_ns + drift · (phone_ns − reference_ns)."""

    offset_ns: float
    drift: float
    reference_ns: int
    buckets: int


class ClockEstimator:
    """Fits robot_ns − phone_ns = offset + drift · t through per-bucket minima.

    Every message is sent at some phone time p and received at robot time
    r = p + offset + drift · (p − p0) + delay, with delay ≥ 0 and random.
    The smallest r − p in a bucket is the one least delayed, so a line through
    the bucket minima tracks offset and drift; what remains is the smallest
    delay of the link, a constant latency. Until the minima span
    ``min_span_s`` the drift is 0 and the offset their smallest.
    """

    def __init__(self, params: ClockParams | None = None) -> None:
        self.params = params or ClockParams()
        self.resets = 0
        self._reset()

    def _reset(self) -> None:
        self._reference_ns: int | None = None
        self._last_phone_ns: int | None = None
        # (bucket index, phone_ns, robot − phone ns) of each bucket's minimum.
        self._buckets: deque[tuple[int, int, int]] = deque()
        self._estimate: ClockEstimate | None = None

    def add(self, phone_ns: int, robot_ns: int) -> None:
        """One message sent at ``phone_ns`` (phone clock) received at ``robot_ns``."""
        params = self.params
        last = self._last_phone_ns
        if last is not None and not 0 <= phone_ns - last <= params.jump_s * 1e9:
            self.restart()
        if self._reference_ns is None:
            self._reference_ns = phone_ns
        self._last_phone_ns = phone_ns
        offset = robot_ns - phone_ns
        index = math.floor((phone_ns - self._reference_ns) / (params.bucket_s * 1e9))
        if self._buckets and self._buckets[-1][0] == index:
            if offset < self._buckets[-1][2]:
                self._buckets[-1] = (index, phone_ns, offset)
                self._estimate = None
        else:
            self._buckets.append((index, phone_ns, offset))
            self._estimate = None
        horizon = index - params.window_s / params.bucket_s
        while self._buckets[0][0] < horizon:
            self._buckets.popleft()

    def restart(self) -> None:
        """Forget the fit (the device's clock restarted from elsewhere)."""
        self.resets += 1
        self._reset()

    def stamp(self, device_ns: int, receive_ns: int) -> int:
        """Add the pair and return the robot time of ``device_ns``.

        The filtered mapping, not the arrival: a message delayed on the link
        keeps the time it was sampled. Never after ``receive_ns`` (nothing
        arrives before it is sent).
        """
        self.add(device_ns, receive_ns)
        mapped = self.to_robot_ns(device_ns)
        return receive_ns if mapped is None else min(mapped, receive_ns)

    def estimate(self) -> ClockEstimate | None:
        """The current fit, ``None`` before the first pair."""
        if self._estimate is None and self._buckets:
            self._estimate = self._fit()
        return self._estimate

    def to_robot_ns(self, phone_ns: int) -> int | None:
        """Robot time of a phone stamp, ``None`` before the first pair."""
        fit = self.estimate()
        if fit is None:
            return None
        return phone_ns + round(
            fit.offset_ns + fit.drift * (phone_ns - fit.reference_ns)
        )

    def _fit(self) -> ClockEstimate:
        reference = self._reference_ns
        assert reference is not None
        points = list(self._buckets)
        ts = [(p - reference) * 1e-9 for _, p, _ in points]
        ys = [float(o) for _, _, o in points]
        if ts[-1] - ts[0] < self.params.min_span_s:
            return ClockEstimate(
                offset_ns=min(ys), drift=0.0, reference_ns=reference, buckets=len(ys)
            )
        # Least squares in seconds about the mean (well conditioned for Unix ns).
        t_mean = sum(ts) / len(ts)
        y_mean = sum(ys) / len(ys)
        stt = sum((t - t_mean) ** 2 for t in ts)
        slope = sum((t - t_mean) * (y - y_mean) for t, y in zip(ts, ys, strict=True))
        limit = self.params.max_drift_ppm * 1e3  # ns per s
        drift_ns_per_s = max(-limit, min(limit, slope / stt))
        return ClockEstimate(
            offset_ns=y_mean - drift_ns_per_s * t_mean,
            drift=drift_ns_per_s * 1e-9,
            reference_ns=reference,
            buckets=len(points),
        )
