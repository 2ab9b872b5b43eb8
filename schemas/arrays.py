"""Bulk arrays on the wire: little-endian bytes in, read-only numpy views out.

Hot-path arrays (scan ranges, grid cells, particles) travel as ``bytes`` so
msgspec copies one buffer instead of building Python lists.
"""

from __future__ import annotations

import numpy as np

FLOAT32 = np.dtype("<f4")
FLOAT64 = np.dtype("<f8")
INT8 = np.dtype("i1")


def pack(values: np.ndarray | list[float], dtype: np.dtype) -> bytes:
    """Bytes of ``values`` as a contiguous array of ``dtype``; never modifies them."""
    return np.ascontiguousarray(values, dtype=dtype).tobytes()


def view(buffer: bytes, dtype: np.dtype, columns: int = 1) -> np.ndarray:
    """A read-only view of ``buffer``, shaped ``(n, columns)`` when columns > 1.

    Raises ``ValueError`` when the buffer is not a whole number of rows.
    """
    row_bytes = dtype.itemsize * columns
    if len(buffer) % row_bytes:
        raise ValueError(
            f"expected a multiple of {row_bytes} bytes ({columns} x {dtype}), "
            f"got {len(buffer)}"
        )
    array = np.frombuffer(buffer, dtype=dtype)
    return array.reshape(-1, columns) if columns > 1 else array
