"""The base of every message on the wire, and the rules for changing one.

Every struct that travels on a key is a ``Message``: frozen, keyword-only and
tagged with its class name (``"type"`` on the wire), so any reader can tell
what it holds and a payload of the wrong type fails with a clear error.

Schema evolution (msgspec's rules, kept strictly):

1. New fields go last and always have a default; old readers ignore them,
   new readers fill them in for old payloads.
2. No field ever changes its type or meaning, and no field is removed or
   renamed: deprecate it in its docstring and stop reading it instead.
3. Messages never set ``forbid_unknown_fields`` (config structs always do).
4. A change that cannot follow these rules is a new message type.
"""

from __future__ import annotations

from typing import ClassVar

import msgspec
import numpy as np


class Message(msgspec.Struct, frozen=True, kw_only=True, tag=True, tag_field="type"):
    """Base class of every message that travels on a Zenoh key.

    ``array_fields`` names the ``bytes`` fields that hold numpy arrays, with
    their dtype and column count, so tools can print them as numbers.
    """

    array_fields: ClassVar[dict[str, tuple[np.dtype, int]]] = {}


class Stamped(Message, frozen=True, kw_only=True):
    """A message taken at a time in a frame: integer ns stamp and frame id."""

    stamp_ns: int = 0
    frame_id: str = ""
