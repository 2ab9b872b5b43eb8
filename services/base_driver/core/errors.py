"""The base_driver core's exception tree (drawn in the package docstring)."""

from __future__ import annotations


class BaseDriverError(Exception):
    """Root of every error the base_driver core raises."""


class ProtocolError(BaseDriverError):
    """A packet from the link could not be turned into a message."""


class FramingError(ProtocolError):
    """COBS decoding failed: a zero code byte or a block past the frame's end."""


class ChecksumError(ProtocolError):
    """The CRC-16 trailer does not match the packet."""


class VersionError(ProtocolError):
    """The packet's protocol version is not the one this driver speaks."""

    def __init__(self, message: str, version: int, message_type: int) -> None:
        super().__init__(message)
        self.version = version
        self.message_type = message_type


class LengthError(ProtocolError):
    """The packet is shorter or longer than its message type requires."""


class UnknownMessageError(ProtocolError):
    """The message type byte is not in the protocol."""


class GeometryError(BaseDriverError):
    """Robot geometry that kinematics cannot use (a non-positive length)."""
