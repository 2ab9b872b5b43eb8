"""What every config section is built from: the base class, the constraint
aliases its fields use, and the cross-field check.

A section is immutable and keyword-only, and a key it does not have is an
error (a misspelt setting must not pass as a default). A field's own bounds
live in its type (``Positive``, ``Probability``, …); what relates two fields
is checked in the section's ``__post_init__`` with :func:`require_below`.
msgspec turns the ``ValueError`` into a validation error at the section's
path, so ``load_config`` reports the file, the section and both values::

    robot.toml: laser_min_dist (8.0) must be below laser_max_dist (7.5) - at `$.slam`

How config reaches a core: a service's ``config.py`` holds its sections (and
only they import this module); its core takes the section objects it needs
as typed arguments, and ``node.py`` passes them in.
"""

from __future__ import annotations

from typing import Annotated

import msgspec
from msgspec import Meta

Positive = Annotated[float, Meta(gt=0.0)]
NonNegative = Annotated[float, Meta(ge=0.0)]
PositiveInt = Annotated[int, Meta(gt=0)]
NonNegativeInt = Annotated[int, Meta(ge=0)]
# A probability that may be certain (0 or 1 allowed) …
Probability = Annotated[float, Meta(ge=0.0, le=1.0)]
# … and one that may not: a log-odds of it stays finite.
OpenProbability = Annotated[float, Meta(gt=0.0, lt=1.0)]


class Section(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """A config section: immutable, keyword-only; an unknown key is an error.

    A subclass says ``frozen=True, kw_only=True`` again, as a message does:
    msgspec inherits them, a type checker reads only the class's own (PEP 681).
    """


def require_below(
    section: object, low: str, high: str, *, or_equal: bool = False
) -> None:
    """Raise ``ValueError`` unless ``section.low`` is below ``section.high``
    (or equal to it, with ``or_equal``). A field that is no number (``"model"``:
    the device's own limit) is not compared."""
    a, b = getattr(section, low), getattr(section, high)
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in (a, b)):
        return
    if a < b or (or_equal and a == b):
        return
    relation = "at most" if or_equal else "below"
    raise ValueError(f"{low} ({a:g}) must be {relation} {high} ({b:g})")
