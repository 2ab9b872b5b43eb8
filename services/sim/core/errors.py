"""The simulator core's exceptions (the tree is drawn in the package docstring)."""

from __future__ import annotations


class SimError(Exception):
    """Base of every error the simulator core raises."""


class WorldError(SimError, ValueError):
    """A world that cannot be built: bad obstacle, bad map, bad start pose."""


class CommandError(SimError, ValueError):
    """A command the simulated hardware cannot take (wrong shape, out of range)."""
