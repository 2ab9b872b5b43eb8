"""Baud-rate auto-detection: try each candidate, lock on the first valid frame."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from .errors import BaudNotFoundError
from .stream import DecoderStats


class Decoder(Protocol):
    """What every model's decoder offers: ``feed`` and its counters."""

    stats: DecoderStats

    def feed(self, data: bytes, stamp_ns: int = 0) -> list[Any]: ...


@dataclass(frozen=True, slots=True)
class BaudLock:
    """The baud that gave a valid frame, its decoder (keep feeding it), the frames."""

    baud: int
    decoder: Decoder
    frames: list[Any]


def detect_baud(
    candidates: Sequence[int],
    read: Callable[[int], Iterable[bytes]],
    make_decoder: Callable[[int], Decoder],
    *,
    budget_bytes: int,
) -> BaudLock:
    """Lock on the first candidate whose bytes decode to at least one frame.

    Parameters
    ----------
    candidates : baud rates in the order to try (Delta-2A: 230400, then 115200).
    read : ``read(baud)`` opens the port at ``baud`` and yields received chunks;
        the caller's I/O, so this function stays pure.
    make_decoder : a fresh decoder for a baud (its byte period depends on it).
    budget_bytes : bytes to read per candidate before giving up on it.
    """
    tried = []
    for baud in candidates:
        decoder = make_decoder(baud)
        seen = 0
        for chunk in read(baud):
            frames = decoder.feed(chunk)
            seen += len(chunk)
            if frames:
                return BaudLock(baud=baud, decoder=decoder, frames=frames)
            if seen >= budget_bytes:
                break
        tried.append(f"{baud} ({seen} bytes)")
    raise BaudNotFoundError(
        "lidar baud detection: expected a frame with a valid checksum at one of "
        f"{list(candidates)}, got none after reading {', '.join(tried) or 'nothing'}"
    )
