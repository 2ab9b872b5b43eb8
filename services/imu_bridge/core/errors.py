"""The imu_bridge core's exceptions (tree drawn in the package docstring)."""

from __future__ import annotations


class ImuBridgeError(Exception):
    """Base of every error the imu_bridge core raises."""


class MessageError(ImuBridgeError):
    """A phone message that does not have the expected layout."""


class UnknownSensorError(MessageError):
    """A well-formed message from a sensor the bridge does not use."""


class MountingError(ImuBridgeError):
    """A mounting that is not a proper rotation, or an unknown preset."""
