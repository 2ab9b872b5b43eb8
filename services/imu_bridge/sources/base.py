"""The one small interface every phone source implements, and its counters."""

from __future__ import annotations

from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from typing import Protocol

from ..core import PhoneSample

NowNs = Callable[[], int]


@dataclass(slots=True)
class SourceStats:
    """Counters a node reports: a reconnecting phone shows as connects > 1."""

    messages: int = 0
    bad_messages: int = 0
    ignored_messages: int = 0
    connects: int = 0
    disconnects: int = 0
    last_error: str = ""


class ImuSource(Protocol):
    """A phone app as an endless stream of sample batches (one per message).

    Samples carry the robot time they were received at, from the ``now_ns``
    clock the source was given. Connection loss is retried, never raised.
    """

    stats: SourceStats

    def batches(self) -> AsyncIterator[list[PhoneSample]]: ...
