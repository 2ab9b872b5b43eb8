"""Cross-field checks of config sections: a minimum below its maximum.

A field's own bounds live in its type (``Annotated[float, Meta(gt=0)]``);
what relates two fields is checked in the section's ``__post_init__`` with
:func:`require_below`. msgspec turns the ``ValueError`` into a validation
error at the section's path, so ``load_config`` reports the file, the
section and both values::

    robot.toml: laser_min_dist (8.0) must be below laser_max_dist (7.5) - at `$.slam`
"""

from __future__ import annotations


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
