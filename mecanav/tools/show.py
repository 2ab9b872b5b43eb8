"""Messages as JSON for people: array fields printed as numbers, not base64."""

from __future__ import annotations

import msgspec
import numpy as np

from schemas import Message
from schemas.arrays import view


def to_printable(message: Message, full: bool = False, head: int = 8) -> dict:
    """``message`` as builtins, each array field as a list (the first ``head``
    values and a count unless ``full``).
    """
    data = msgspec.to_builtins(message, builtin_types=(bytes,))
    for name, (dtype, columns) in message.array_fields.items():
        array: np.ndarray = view(getattr(message, name), dtype, columns)
        values = array if full else array[:head]
        data[name] = values.tolist()
        if not full and len(array) > head:
            data[f"{name}_count"] = len(array)
    return data


def to_json_line(message: Message, full: bool = False) -> str:
    return msgspec.json.encode(to_printable(message, full)).decode()
