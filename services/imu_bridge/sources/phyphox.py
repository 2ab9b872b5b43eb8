"""phyphox source: HTTP polling of the phone's ``/get`` with incremental reads."""

from __future__ import annotations

import asyncio
import logging
import urllib.error
import urllib.request
from collections.abc import AsyncIterator, Mapping

from ..core import MessageError, PhoneSample, SensorKind
from ..core.phyphox import Buffers, PhyphoxReader, parse_control_reply
from .base import NowNs, SourceStats

log = logging.getLogger(__name__)


class PhyphoxSource:
    """Polls ``http://host:port/get`` every ``period_s``; starts the measurement."""

    def __init__(
        self,
        host: str,
        port: int,
        sensors: Mapping[SensorKind, Buffers],
        *,
        now_ns: NowNs,
        period_s: float = 0.05,
        timeout_s: float = 1.0,
        reconnect_period_s: float = 1.0,
        start_measurement: bool = True,
    ) -> None:
        self._base = f"http://{host}:{port}"
        self._sensors = dict(sensors)
        self._now_ns = now_ns
        self._period_s = period_s
        self._timeout_s = timeout_s
        self._reconnect_period_s = reconnect_period_s
        self._start = start_measurement
        self.stats = SourceStats()

    def _get(self, path: str) -> bytes:
        with urllib.request.urlopen(self._base + path, timeout=self._timeout_s) as r:
            return r.read()

    async def batches(self) -> AsyncIterator[list[PhoneSample]]:
        reader = PhyphoxReader(self._sensors)
        connected = False
        while True:
            try:
                if not connected and self._start:
                    reply = await asyncio.to_thread(self._get, "/control?cmd=start")
                    if not parse_control_reply(reply):
                        log.warning("phyphox refused to start the measurement")
                body = await asyncio.to_thread(self._get, reader.query())
            except (OSError, urllib.error.URLError, MessageError) as exc:
                if connected:
                    self.stats.disconnects += 1
                connected = False
                self.stats.last_error = f"{type(exc).__name__}: {exc}"
                await asyncio.sleep(self._reconnect_period_s)
                continue
            if not connected:
                connected = True
                self.stats.connects += 1
            try:
                samples: list[PhoneSample] = list(reader.parse(body, self._now_ns()))
            except MessageError as exc:
                self.stats.bad_messages += 1
                self.stats.last_error = str(exc)
                samples = []
            if samples:
                self.stats.messages += 1
                yield samples
            await asyncio.sleep(self._period_s)
