"""The fusion core's exceptions (the tree is drawn in the package docstring)."""

from __future__ import annotations


class FusionError(Exception):
    """Base of every error the fusion core raises."""


class ConfigError(FusionError):
    """The configuration cannot build a filter (e.g. a non-PD covariance)."""


class UnknownSensorError(FusionError):
    """A measurement names a sensor the configuration does not define."""


class MeasurementShapeError(FusionError):
    """A measurement's arrays do not have the shapes its type documents."""


class BadPoseError(FusionError):
    """A set_pose request with a wrong shape or NaN/inf values."""
