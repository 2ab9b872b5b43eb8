"""Phone-app sources: the network I/O in front of the pure parsers.

Each source is one class with a ``stats`` counter and an async iterator of
sample batches (``ImuSource``); adding an app means adding one such class.
"""

from .base import ImuSource, SourceStats
from .hyperimu import HyperImuTcpSource, HyperImuUdpSource
from .phyphox import PhyphoxSource
from .sensorserver import SensorServerSource
from .thread import SourceThread

__all__ = [
    "HyperImuTcpSource",
    "HyperImuUdpSource",
    "ImuSource",
    "PhyphoxSource",
    "SensorServerSource",
    "SourceStats",
    "SourceThread",
]
