"""AMCL's exceptions (the tree is drawn in the package docstring)."""


class AmclError(Exception):
    """Base of every error the AMCL core raises."""


class MapError(AmclError, ValueError):
    """The occupancy grid cannot be used: shape, values, resolution, free space."""


class ScanError(AmclError, ValueError):
    """A scan's arrays disagree or hold impossible values."""


class PoseError(AmclError, ValueError):
    """An initial pose or covariance is not finite, not PSD, or off free space."""
