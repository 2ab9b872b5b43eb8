"""Pure imu_bridge core: phone-app parsers, mounting, combination (clock mapping:
mecanav.device_clock).

Parsers raise on a message they cannot read; sources count and skip it::

    ImuBridgeError
    ├── MessageError            a phone message without the expected layout
    │   └── UnknownSensorError  a well-formed message from an unused sensor
    └── MountingError           not a proper rotation, or an unknown preset
"""

from .bridge import BridgeStatus, PhoneBridge
from .combine import CombineParams, Combiner
from .errors import ImuBridgeError, MessageError, MountingError, UnknownSensorError
from .mounting import Mounting
from .samples import (
    ImuSample,
    PhoneSample,
    RotationSample,
    SensorKind,
    VectorSample,
)
from .stale import StaleWatch

__all__ = [
    "BridgeStatus",
    "CombineParams",
    "Combiner",
    "ImuBridgeError",
    "ImuSample",
    "MessageError",
    "Mounting",
    "MountingError",
    "PhoneBridge",
    "PhoneSample",
    "RotationSample",
    "SensorKind",
    "StaleWatch",
    "UnknownSensorError",
    "VectorSample",
]
