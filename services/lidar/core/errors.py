"""The lidar core's exceptions (tree drawn in the package docstring)."""

from __future__ import annotations


class LidarError(Exception):
    """Base of every error the lidar core raises."""


class BaudNotFoundError(LidarError):
    """No candidate baud rate produced a frame with a valid checksum."""


class ResponseError(LidarError):
    """A device reply does not have the layout its descriptor announced."""


class ScanConfigError(LidarError):
    """Assembly parameters that cannot describe a scan (e.g. zero bins)."""
