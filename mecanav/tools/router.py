"""``mecanav router``: a Zenoh router in a Python process (no zenohd needed)."""

from __future__ import annotations

import logging
import threading

import msgspec

from mecanav.config import MecanavConfig
from mecanav.runtime import open_session, stop_on_signals

log = logging.getLogger(__name__)


def run_router(config: MecanavConfig) -> int:
    settings = msgspec.structs.replace(config.zenoh, mode="router")
    stop = threading.Event()
    stop_on_signals(stop.set)
    with open_session(settings):
        log.info("router listening on %s", settings.listen or "the default endpoints")
        stop.wait()
    return 0
