"""HyperIMU (Android): an incremental line splitter and CSV lines → typed samples."""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

import numpy as np

from .errors import MessageError
from .samples import (
    PhoneSample,
    RotationSample,
    SensorKind,
    VectorSample,
    rotation_vector_quaternion,
)

_SEPARATORS = re.compile(rb"\r\n|\n|\r|#")
VALUES_PER_SENSOR = 3


class LineSplitter:
    """Cuts a byte stream into lines at ``\\r\\n``, ``\\n``, ``\\r`` or ``#``.

    Any chunking gives the same lines; a run longer than ``max_line_bytes``
    without a separator is garbage and is dropped (counted in ``dropped_bytes``)
    so a stream without separators cannot grow the buffer without bound.
    Non-UTF-8 bytes are replaced, leaving the line to fail in ``parse_line``.
    """

    def __init__(self, max_line_bytes: int = 1024) -> None:
        self._max = max_line_bytes
        self._pending = bytearray()
        self.dropped_bytes = 0

    def feed(self, data: bytes) -> list[str]:
        """Add bytes; return the complete, non-empty lines they end."""
        self._pending += data
        parts = _SEPARATORS.split(bytes(self._pending))
        tail = parts.pop()
        if len(tail) > self._max:
            self.dropped_bytes += len(tail)
            tail = b""
        self._pending = bytearray(tail)
        lines = []
        for part in parts:
            if len(part) > self._max:
                self.dropped_bytes += len(part)
            elif part.strip():
                lines.append(part.decode("utf-8", "replace").strip())
        return lines


def parse_line(
    line: str,
    order: Sequence[str],
    receive_ns: int,
) -> list[PhoneSample]:
    """One CSV line: an optional leading Unix ms stamp, then 3 values per sensor.

    ``order`` names the sensors as enabled in the app; names other than
    ``accelerometer``, ``gyroscope`` and ``rotation_vector`` are read and
    skipped. Without a stamp the phone time is the receive time.
    """
    fields = [f.strip() for f in line.split(",")]
    expected = VALUES_PER_SENSOR * len(order)
    if len(fields) not in (expected, expected + 1):
        raise MessageError(
            f"HyperIMU line: expected {expected} values for {list(order)} "
            f"(+1 optional stamp), got {len(fields)} in {line[:80]!r}"
        )
    phone_ns = receive_ns
    if len(fields) == expected + 1:
        phone_ns = _unix_ms_to_ns(fields.pop(0), line)
    try:
        numbers = [float(f) for f in fields]
    except ValueError:
        raise MessageError(
            f"HyperIMU line: expected numbers, got {line[:80]!r}"
        ) from None
    if not all(math.isfinite(v) for v in numbers):
        raise MessageError(f"HyperIMU line: expected finite numbers, got {line[:80]!r}")
    samples: list[PhoneSample] = []
    for i, name in enumerate(order):
        values = numbers[VALUES_PER_SENSOR * i : VALUES_PER_SENSOR * (i + 1)]
        if name == SensorKind.ROTATION_VECTOR:
            samples.append(
                RotationSample(
                    phone_ns=phone_ns,
                    receive_ns=receive_ns,
                    quat_xyzw=rotation_vector_quaternion(values),
                )
            )
        elif name in (SensorKind.ACCELEROMETER, SensorKind.GYROSCOPE):
            samples.append(
                VectorSample(
                    kind=SensorKind(name),
                    phone_ns=phone_ns,
                    receive_ns=receive_ns,
                    xyz=np.array(values),
                )
            )
    return samples


def _unix_ms_to_ns(field: str, line: str) -> int:
    """Exact for integer milliseconds (a float would round Unix ns)."""
    try:
        return int(field) * 1_000_000
    except ValueError:
        pass
    try:
        value = float(field)
    except ValueError:
        raise MessageError(
            f"HyperIMU line: expected a Unix ms stamp first, got {line[:80]!r}"
        ) from None
    if not math.isfinite(value):
        raise MessageError(f"HyperIMU line: expected a finite stamp, got {line[:80]!r}")
    return round(value * 1e6)
