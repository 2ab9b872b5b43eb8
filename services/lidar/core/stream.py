"""Byte-stream plumbing shared by the decoders: counters, per-byte arrival stamps."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass


@dataclass(slots=True)
class DecoderStats:
    """Running counters of one decoder; a node reports them in its status message.

    ``bad_bytes`` were skipped while searching for a frame, ``checksum_failures``
    are candidate frames whose checksum did not verify, ``resyncs`` counts the
    runs of skipped bytes (one per loss of lock), ``ignored_frames`` are valid
    frames of a kind the decoder does not use.
    """

    bytes_in: int = 0
    frames: int = 0
    bad_bytes: int = 0
    checksum_failures: int = 0
    resyncs: int = 0
    ignored_frames: int = 0


class ArrivalClock:
    """Estimates when each byte of a stream arrived from per-chunk receive stamps.

    A chunk read at ``stamp_ns`` holds bytes that arrived over the preceding
    ``n · byte_period_ns`` (but not before the previous chunk was read); bytes
    are spread evenly over that span, the last one landing on ``stamp_ns``.
    With ``byte_period_ns = 0`` every byte gets its chunk's stamp.
    """

    def __init__(self, byte_period_ns: float = 0.0) -> None:
        self._byte_period_ns = byte_period_ns
        self._chunks: deque[tuple[int, int, int, int]] = deque()
        self._end = 0
        self._last_stamp_ns: int | None = None

    def note(self, n_bytes: int, stamp_ns: int) -> None:
        """Record that the next ``n_bytes`` of the stream were read at ``stamp_ns``."""
        if n_bytes <= 0:
            return
        first_ns = stamp_ns - int(n_bytes * self._byte_period_ns)
        if self._last_stamp_ns is not None:
            first_ns = max(first_ns, self._last_stamp_ns)
        first_ns = min(first_ns, stamp_ns)
        start = self._end
        self._end += n_bytes
        self._chunks.append((start, self._end, first_ns, stamp_ns))
        self._last_stamp_ns = stamp_ns

    def stamp_at(self, position: int) -> int:
        """Estimated arrival time (ns) of the byte at absolute stream ``position``."""
        for start, end, first_ns, last_ns in self._chunks:
            if start <= position < end:
                fraction = (position - start + 1) / (end - start)
                return first_ns + int(fraction * (last_ns - first_ns))
        return self._last_stamp_ns if self._last_stamp_ns is not None else 0

    def forget_before(self, position: int) -> None:
        """Drop chunks that lie wholly before ``position`` (already decoded)."""
        while self._chunks and self._chunks[0][1] <= position:
            self._chunks.popleft()


class ByteBuffer:
    """A receive buffer that knows the absolute stream position of its start."""

    def __init__(self, byte_period_ns: float = 0.0) -> None:
        self.data = bytearray()
        self.base = 0
        self.clock = ArrivalClock(byte_period_ns)

    def append(self, chunk: bytes, stamp_ns: int) -> None:
        self.data += chunk
        self.clock.note(len(chunk), stamp_ns)

    def stamp_at(self, offset: int) -> int:
        """Arrival stamp of the byte ``offset`` bytes into the buffer."""
        return self.clock.stamp_at(self.base + offset)

    def consume(self, n_bytes: int) -> None:
        """Discard the first ``n_bytes`` (decoded or skipped)."""
        if n_bytes <= 0:
            return
        del self.data[:n_bytes]
        self.base += n_bytes
        self.clock.forget_before(self.base)


class SkipTracker:
    """Counts skipped bytes and the runs they form (one resync per run)."""

    def __init__(self, stats: DecoderStats) -> None:
        self._stats = stats
        self._skipping = False

    def skip(self, n_bytes: int) -> None:
        if n_bytes <= 0:
            return
        self._stats.bad_bytes += n_bytes
        if not self._skipping:
            self._stats.resyncs += 1
            self._skipping = True

    def locked(self) -> None:
        """A valid frame was decoded: the next skipped byte starts a new run."""
        self._skipping = False
