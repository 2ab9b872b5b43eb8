"""phyphox remote access: incremental ``/get`` requests and their JSON buffers."""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .errors import MessageError
from .samples import SensorKind, VectorSample, finite_number

_RESULT = re.compile(rb'^\s*\{\s*"result"\s*[:=]\s*(true|false)\s*\}\s*$')


@dataclass(frozen=True, slots=True)
class Buffers:
    """The experiment's buffer names of one sensor: three axes and its time."""

    x: str
    y: str
    z: str
    time: str


class PhyphoxReader:
    """Builds ``/get`` queries asking only for values newer than the last seen.

    ``buffer=T|time`` is phyphox's "values after T on this time buffer"; the
    first query asks for the latest value only. Experiment time (s since
    start) becomes ``phone_ns``.
    """

    def __init__(self, sensors: Mapping[SensorKind, Buffers]) -> None:
        self._sensors = dict(sensors)
        self._last_s: dict[SensorKind, float | None] = dict.fromkeys(sensors)

    def query(self) -> str:
        """The path and query of the next ``/get`` request."""
        parts = []
        for kind, names in self._sensors.items():
            last = self._last_s[kind]
            for axis in (names.x, names.y, names.z):
                parts.append(axis if last is None else f"{axis}={last!r}|{names.time}")
            parts.append(names.time if last is None else f"{names.time}={last!r}")
        return "/get?" + "&".join(parts)

    def parse(self, body: bytes | str, receive_ns: int) -> list[VectorSample]:
        """Samples of a ``/get`` reply newer than those returned before, by time."""
        try:
            reply = json.loads(body)
            buffers = reply["buffer"]
        except (ValueError, KeyError, TypeError, UnicodeDecodeError):
            raise MessageError(
                f"phyphox /get: expected JSON with a 'buffer' object, got {body[:80]!r}"
            ) from None
        samples: list[VectorSample] = []
        for kind, names in self._sensors.items():
            columns = [
                _column(buffers, name)
                for name in (names.x, names.y, names.z, names.time)
            ]
            last = self._last_s[kind]
            for x, y, z, t in zip(*columns, strict=False):
                values = (x, y, z, t)
                # Experiment seconds beyond ±2⁶³ ns are no time a phone reports.
                if not all(finite_number(v) for v in values) or abs(t) > 9.2e9:
                    continue
                if last is not None and t <= last:
                    continue
                samples.append(
                    VectorSample(
                        kind=kind,
                        phone_ns=round(t * 1e9),
                        receive_ns=receive_ns,
                        xyz=np.array([x, y, z], dtype=np.float64),
                    )
                )
                last = t
            self._last_s[kind] = last
        samples.sort(key=lambda s: s.phone_ns)
        return samples


def _column(buffers: object, name: str) -> Sequence[object]:
    entry = buffers.get(name) if isinstance(buffers, dict) else None
    if not isinstance(entry, dict) or "buffer" not in entry:
        raise MessageError(
            f"phyphox /get: expected buffer {name!r}, got "
            f"{sorted(buffers) if isinstance(buffers, dict) else buffers!r}"
        )
    column = entry["buffer"]
    if not isinstance(column, list):
        raise MessageError(f"phyphox buffer {name!r}: expected a list, got {column!r}")
    return column


def parse_control_reply(body: bytes) -> bool:
    """``/control`` replies ``{"result" = true}`` (not JSON); accept ``:`` too."""
    match = _RESULT.match(body)
    if match is None:
        raise MessageError(
            f'phyphox /control: expected {{"result" = true|false}}, got {body[:80]!r}'
        )
    return match.group(1) == b"true"
