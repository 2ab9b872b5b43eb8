"""Clean shutdown: SIGINT and SIGTERM stop the node's loop; a second one exits."""

from __future__ import annotations

import logging
import os
import signal
from collections.abc import Callable

log = logging.getLogger(__name__)


def stop_on_signals(stop: Callable[[], None]) -> None:
    """Call ``stop`` on the first SIGINT/SIGTERM; exit at once on the second."""
    received: list[int] = []

    def handler(signum: int, _frame) -> None:
        if received:
            log.error("second %s: exiting now", signal.Signals(signum).name)
            os._exit(128 + signum)
        received.append(signum)
        log.info("%s: stopping", signal.Signals(signum).name)
        stop()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
