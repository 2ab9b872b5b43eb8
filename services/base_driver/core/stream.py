"""Incremental decoder for the byte stream from the Due: frames in, messages out.

It never raises on what arrives: every dropped byte and broken frame is counted
in :class:`LinkStats`, and telemetry sequence gaps are tracked, so the node can
report the link's health in ``base/state``.
"""

from __future__ import annotations

import msgspec

from services.base_driver.core.errors import (
    ChecksumError,
    FramingError,
    LengthError,
    UnknownMessageError,
    VersionError,
)
from services.base_driver.core.framing import cobs_decode
from services.base_driver.core.protocol import (
    MAX_PACKET_BYTES,
    Message,
    Telemetry,
    decode_packet,
)

_MAX_FRAME_BYTES = MAX_PACKET_BYTES + MAX_PACKET_BYTES // 254 + 1
"""Longest COBS frame (without delimiter) a valid packet can produce."""


class LinkStats(msgspec.Struct, frozen=True, kw_only=True):
    """Cumulative link counters since the decoder was made (or reset)."""

    bytes_in: int = 0
    frames_ok: int = 0
    bad_bytes: int = 0
    """Bytes of every dropped frame, delimiters included."""
    framing_errors: int = 0
    """COBS could not be undone (a cut frame usually ends up here)."""
    crc_errors: int = 0
    version_errors: int = 0
    unknown_types: int = 0
    truncated: int = 0
    """Shorter than header + CRC, or a body size other than its type's."""
    oversized: int = 0
    """Longer than any valid frame; dropped up to the next delimiter."""
    seq_gaps: int = 0
    """Telemetry sequence jumps forward by more than one."""
    packets_lost: int = 0
    """Telemetry packets missing in those jumps."""
    seq_resets: int = 0
    """Telemetry sequence went backwards: the firmware restarted."""


class ForeignPacket(msgspec.Struct, frozen=True, kw_only=True):
    """A packet with a good CRC but another protocol version: a firmware that
    speaks another protocol (byte 0 is the version in every version)."""

    version: int
    message_type: int


class StreamDecoder:
    """Split a serial byte stream on 0x00, decode each frame, count failures.

    Frames longer than a valid packet can be are dropped as they grow (so a
    stream with no delimiter cannot exhaust memory) and counted as oversized.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self._discarding = False
        self._last_seq: int | None = None
        self._c = dict.fromkeys(LinkStats.__struct_fields__, 0)

    def feed(self, data: bytes) -> list[Message | ForeignPacket]:
        """Consume ``data`` and return the messages completed by it, in order,
        with a :class:`ForeignPacket` for each packet of another protocol version."""
        self._c["bytes_in"] += len(data)
        out: list[Message | ForeignPacket] = []
        *frames, tail = data.split(b"\x00")
        for chunk in frames:
            if self._buf or self._discarding:
                self._append(chunk)
                discarded = self._discarding
                self._discarding = False
                chunk = bytes(self._buf)
                self._buf.clear()
                if discarded:
                    continue
            elif len(chunk) > _MAX_FRAME_BYTES:
                self._c["oversized"] += 1
                self._c["bad_bytes"] += len(chunk) + 1
                continue
            if chunk:
                msg = self._decode(chunk)
                if msg is not None:
                    out.append(msg)
        if tail:
            self._append(tail)
        return out

    def stats(self) -> LinkStats:
        """A snapshot of the counters."""
        return LinkStats(**self._c)

    def _append(self, chunk: bytes) -> None:
        if self._discarding:
            self._c["bad_bytes"] += len(chunk)
            return
        self._buf += chunk
        if len(self._buf) > _MAX_FRAME_BYTES:
            self._c["oversized"] += 1
            self._c["bad_bytes"] += len(self._buf)
            self._buf.clear()
            self._discarding = True

    def _decode(self, frame: bytes) -> Message | ForeignPacket | None:
        c = self._c
        try:
            msg = decode_packet(cobs_decode(frame))
        except FramingError:
            c["framing_errors"] += 1
        except ChecksumError:
            c["crc_errors"] += 1
        except VersionError as err:
            c["version_errors"] += 1
            c["bad_bytes"] += len(frame) + 1
            return ForeignPacket(version=err.version, message_type=err.message_type)
        except UnknownMessageError:
            c["unknown_types"] += 1
        except LengthError:
            c["truncated"] += 1
        else:
            c["frames_ok"] += 1
            if type(msg) is Telemetry:
                self._track_seq(msg.seq)
            return msg
        c["bad_bytes"] += len(frame) + 1
        return None

    def _track_seq(self, seq: int) -> None:
        last = self._last_seq
        self._last_seq = seq
        if last is None:
            return
        step = (seq - last) & 0xFFFFFFFF
        if step == 1:
            return
        if step == 0 or step > 0x7FFFFFFF:
            # Repeated or backwards: the firmware restarted (seq restarts at 0).
            self._c["seq_resets"] += 1
            return
        self._c["seq_gaps"] += 1
        self._c["packets_lost"] += step - 1
