"""The small runtime every service uses: Zenoh node, clocks, transforms, logging.

Public surface::

    Node, Publisher, Latest           (mecanav.runtime.node)
    Sample, Refused, Tick, Call       (what ``Node.inputs`` yields)
    ServiceError, ServiceUnavailable, ServiceTimeout
    ZenohSettings, open_session
    Clock, WallClock, SettableClock
    TransformBuffer, TransformError, UnknownFrame, NotConnected, ExtrapolationError
"""

from mecanav.runtime.clock import Clock, SettableClock, WallClock
from mecanav.runtime.events import Call, Refused, Sample, Tick
from mecanav.runtime.log import setup_logging
from mecanav.runtime.node import (
    Latest,
    Node,
    Publisher,
    ServiceError,
    ServiceTimeout,
    ServiceUnavailable,
)
from mecanav.runtime.session import ZenohSettings, open_session
from mecanav.runtime.signals import exit_on_sigterm, stop_on_signals
from mecanav.runtime.tf import (
    ExtrapolationError,
    NotConnected,
    TransformBuffer,
    TransformError,
    UnknownFrame,
)

__all__ = [
    "Call",
    "Clock",
    "ExtrapolationError",
    "Latest",
    "Node",
    "NotConnected",
    "Publisher",
    "Refused",
    "Sample",
    "ServiceError",
    "ServiceTimeout",
    "ServiceUnavailable",
    "SettableClock",
    "Tick",
    "TransformBuffer",
    "TransformError",
    "UnknownFrame",
    "WallClock",
    "ZenohSettings",
    "open_session",
    "setup_logging",
    "exit_on_sigterm",
    "stop_on_signals",
]
