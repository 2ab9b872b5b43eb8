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


def exit_on_sigterm() -> None:
    """End the process on SIGTERM the way Ctrl-C does: unwinding, so cleanup runs.

    Python's default SIGTERM ends a process on the spot: a ``mecanav demo`` or
    ``mecanav bench`` stopped that way left the simulator and every service
    its ``Stack`` had started (in their own sessions) running. The exit code
    is the shell's for a signal, 128 + 15.
    """

    def handler(signum: int, _frame) -> None:
        log.info("%s: stopping", signal.Signals(signum).name)
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, handler)
