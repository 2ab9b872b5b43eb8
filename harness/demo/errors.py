"""The demo's one error: a phase that could not run."""

from __future__ import annotations


class DemoError(RuntimeError):
    """A phase could not run: what was expected, what happened, which phase."""
