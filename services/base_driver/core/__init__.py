"""Pure core of base_driver: the Due wire protocol, mecanum kinematics, wheel odometry.

Numpy and stdlib only (msgspec for message structs). Exceptions::

    BaseDriverError
     ├── ProtocolError            a packet could not become a message
     │    ├── FramingError        bad COBS
     │    ├── ChecksumError       CRC-16 mismatch
     │    ├── VersionError        wrong protocol version byte
     │    ├── LengthError         truncated or oversized for its type
     │    └── UnknownMessageError type byte not in the protocol
     └── GeometryError            unusable wheel geometry

The stream decoder never raises: it counts every failure in ``LinkStats``.
"""

from services.base_driver.core.errors import (
    BaseDriverError,
    ChecksumError,
    FramingError,
    GeometryError,
    LengthError,
    ProtocolError,
    UnknownMessageError,
    VersionError,
)

__all__ = [
    "BaseDriverError",
    "ChecksumError",
    "FramingError",
    "GeometryError",
    "LengthError",
    "ProtocolError",
    "UnknownMessageError",
    "VersionError",
]
