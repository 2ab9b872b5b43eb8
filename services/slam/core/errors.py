"""The SLAM core's exceptions (the tree is drawn in the package docstring)."""


class SlamError(Exception):
    """Base of every error the SLAM core raises."""


class ScanError(SlamError, ValueError):
    """A scan whose arrays do not fit together or are out of order."""


class GridError(SlamError, ValueError):
    """A grid built or queried with impossible geometry."""


class StateError(SlamError, ValueError):
    """A saved state whose parts do not fit together."""
