"""A bounded, time-ordered record of filter states for rewind and replay.

robot_localization's ``smooth_lagged_data`` keeps the filter state after
every measurement and the measurements themselves (``ros_filter.cpp``,
``revertTo``); a late measurement rewinds to the last state not newer than
it and replays everything after. Entries here hold the state *after* their
event; an event is a measurement part or a bare prediction (``None``), so
replaying reproduces the in-order computation step for step. States are
never modified in place by the filter, so entries share arrays with it.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from .prepare import Part


@dataclass(frozen=True, slots=True)
class Entry:
    """The filter after ``event`` (a part, or ``None`` for a prediction)."""

    stamp_ns: int
    event: Part | None
    state: np.ndarray
    covariance: np.ndarray


@dataclass(frozen=True, slots=True)
class Rewind:
    """Where a rewind landed (``base``, kept) and what it undid, in order."""

    base: Entry
    undone: list[Entry]


class History:
    """Entries spanning at most ``length_ns`` behind the newest one.

    The oldest entry is the floor: nothing older can be replayed.
    """

    def __init__(self, length_ns: int) -> None:
        self._length_ns = length_ns
        self._entries: deque[Entry] = deque()

    def __len__(self) -> int:
        return len(self._entries)

    def clear(self) -> None:
        self._entries.clear()

    def append(self, entry: Entry) -> None:
        """Record ``entry`` (not older than the newest) and drop expired ones."""
        entries = self._entries
        entries.append(entry)
        horizon = entry.stamp_ns - self._length_ns
        while len(entries) > 1 and entries[1].stamp_ns <= horizon:
            entries.popleft()

    def rewind(self, stamp_ns: int) -> Rewind | None:
        """Cut the record back to the newest entry at or before ``stamp_ns``.

        ``None`` when ``stamp_ns`` is older than the whole record.
        """
        entries = self._entries
        if not entries or entries[0].stamp_ns > stamp_ns:
            return None
        undone: list[Entry] = []
        while entries[-1].stamp_ns > stamp_ns:
            undone.append(entries.pop())
        undone.reverse()
        return Rewind(base=entries[-1], undone=undone)
