"""The console core's exceptions (the tree is drawn in the package docstring)."""


class ConsoleError(ValueError):
    """Something the console cannot show or do, and why."""


class BadCommand(ConsoleError):
    """A browser message that is not a known command."""


class GridMismatch(ConsoleError):
    """A map update that does not fit the grid held."""
