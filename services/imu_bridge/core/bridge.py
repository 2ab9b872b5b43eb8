"""The whole phone → base_link path: clock mapping, combination, staleness."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from .clock import ClockEstimate, ClockEstimator, ClockParams
from .combine import CombineParams, Combiner
from .mounting import Mounting
from .samples import ImuSample, PhoneSample, SensorKind
from .stale import StaleWatch


@dataclass(frozen=True, slots=True)
class BridgeStatus:
    """What the node reports: per-sensor staleness, clock fit, counters."""

    stale: dict[SensorKind, bool]
    clock: ClockEstimate | None
    clock_resets: int
    stale_events: int
    samples: int
    published: int


class PhoneBridge:
    """Maps phone samples to robot time and combines them into base_link Imus.

    Output stamps never go backwards and never lie after the receive time
    (a message cannot arrive before it was sent).
    """

    def __init__(
        self,
        mounting: Mounting,
        *,
        combine: CombineParams | None = None,
        clock: ClockParams | None = None,
        stale_after_s: float = 0.5,
        sensors: Sequence[SensorKind] = tuple(SensorKind),
    ) -> None:
        self._combiner = Combiner(mounting, combine)
        self._clock = ClockEstimator(clock)
        self._watches = {kind: StaleWatch(stale_after_s) for kind in sensors}
        self._last_stamp_ns: int | None = None
        self._rate_sensor = self._combiner.params.rate_sensor
        self._samples = 0
        self._published = 0

    def push(self, samples: Sequence[PhoneSample]) -> list[ImuSample]:
        """Add samples in arrival order; return the Imus they complete.

        Samples sharing a phone stamp (one HyperIMU line) are taken with the
        rate sensor last, so its Imu holds its siblings.
        """
        ordered = sorted(
            samples, key=lambda s: (s.phone_ns, s.kind == self._rate_sensor)
        )
        out = []
        for sample in ordered:
            self._samples += 1
            watch = self._watches.get(sample.kind)
            if watch is not None:
                watch.touch(sample.receive_ns)
            stamp = self._clock.stamp(sample.phone_ns, sample.receive_ns)
            if self._last_stamp_ns is not None:
                stamp = max(stamp, self._last_stamp_ns)
            imu = self._combiner.push(sample, stamp)
            if imu is not None:
                self._last_stamp_ns = stamp
                self._published += 1
                out.append(imu)
        return out

    def status(self, now_ns: int) -> BridgeStatus:
        return BridgeStatus(
            stale={kind: w.is_stale(now_ns) for kind, w in self._watches.items()},
            clock=self._clock.estimate(),
            clock_resets=self._clock.resets,
            stale_events=sum(w.stale_events for w in self._watches.values()),
            samples=self._samples,
            published=self._published,
        )
