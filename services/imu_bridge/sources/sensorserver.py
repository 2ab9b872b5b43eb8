"""Sensor Server source: a WebSocket client to the phone's server."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator, Sequence

from websockets.asyncio.client import connect
from websockets.exceptions import WebSocketException

from ..core import MessageError, PhoneSample, SensorKind, UnknownSensorError
from ..core.sensorserver import ANDROID_NAMES, connect_path, parse_message
from .base import NowNs, SourceStats

log = logging.getLogger(__name__)


class SensorServerSource:
    """Connects to ``ws://host:port/sensor(s)/connect``; reconnects after a loss."""

    def __init__(
        self,
        host: str,
        port: int,
        kinds: Sequence[SensorKind],
        *,
        now_ns: NowNs,
        reconnect_period_s: float = 1.0,
        open_timeout_s: float = 5.0,
    ) -> None:
        self.url = f"ws://{host}:{port}{connect_path(kinds)}"
        self._single_type = ANDROID_NAMES[kinds[0]] if len(kinds) == 1 else None
        self._now_ns = now_ns
        self._reconnect_period_s = reconnect_period_s
        self._open_timeout_s = open_timeout_s
        self.stats = SourceStats()

    async def batches(self) -> AsyncIterator[list[PhoneSample]]:
        while True:
            try:
                # websockets' keepalive pings find a phone that left the Wi-Fi.
                async with connect(self.url, open_timeout=self._open_timeout_s) as ws:
                    self.stats.connects += 1
                    log.info("connected to %s", self.url)
                    async for message in ws:
                        sample = self._parse(message)
                        if sample is not None:
                            yield [sample]
                self.stats.disconnects += 1
            except (OSError, TimeoutError, WebSocketException) as exc:
                error = f"{type(exc).__name__}: {exc}"
                # Warn once per distinct failure; a phone that stays away is quiet.
                level = (
                    logging.DEBUG if error == self.stats.last_error else logging.WARNING
                )
                log.log(level, "Sensor Server %s: %s", self.url, error)
                self.stats.last_error = error
            await asyncio.sleep(self._reconnect_period_s)

    def _parse(self, message: str | bytes) -> PhoneSample | None:
        try:
            sample = parse_message(message, self._now_ns(), self._single_type)
        except UnknownSensorError:
            self.stats.ignored_messages += 1
            return None
        except MessageError as exc:
            self.stats.bad_messages += 1
            self.stats.last_error = str(exc)
            return None
        self.stats.messages += 1
        return sample
