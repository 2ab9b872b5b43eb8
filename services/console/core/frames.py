"""Binary WebSocket frames for grids: a JSON header, then deflated cells.

Layout: a little-endian uint32 header length, the header as UTF-8 JSON, then
the payload. Grid payloads are the int8 cells of each tile in the header's
order, concatenated and deflated (zlib), which browsers undo with
``DecompressionStream("deflate")``.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

import msgspec
import numpy as np

from schemas import OccupancyGrid
from services.console.core.tiles import GridChange, GridGeometry

_HEADER_LENGTH = struct.Struct("<I")


def pack_frame(header: dict, payload: bytes = b"") -> bytes:
    """One binary frame: header length, JSON header, payload."""
    text = msgspec.json.encode(header)
    return _HEADER_LENGTH.pack(len(text)) + text + payload


@dataclass(frozen=True)
class Frame:
    header: dict
    payload: bytes


def unpack_frame(frame: bytes) -> Frame:
    """The header and payload of a frame made by ``pack_frame``."""
    (length,) = _HEADER_LENGTH.unpack_from(frame)
    start = _HEADER_LENGTH.size
    header = msgspec.json.decode(frame[start : start + length])
    return Frame(header, frame[start + length :])


def _geometry(geometry: GridGeometry) -> dict:
    o = geometry.origin
    return {
        "width": geometry.width,
        "height": geometry.height,
        "resolution_m": geometry.resolution_m,
        "origin": {"x": o.x, "y": o.y, "yaw": o.yaw},
    }


def grid_frame(
    layer: str, geometry: GridGeometry, change: GridChange, level: int
) -> bytes | None:
    """The frame that brings a browser's copy of ``layer`` up to date.

    None when nothing changed.
    """
    if not change.tiles:
        return None
    tiles = [{"x": t.x, "y": t.y, "w": t.width, "h": t.height} for t in change.tiles]
    payload = zlib.compress(
        b"".join(np.ascontiguousarray(t.cells).tobytes() for t in change.tiles),
        level,
    )
    header = {
        "kind": "grid",
        "layer": layer,
        "full": change.full,
        **_geometry(geometry),
        "tiles": tiles,
    }
    return pack_frame(header, payload)


def local_grid_frame(layer: str, grid: OccupancyGrid, level: int) -> bytes:
    """A small grid sent whole each time (the local costmap)."""
    geometry = GridGeometry(grid.width, grid.height, grid.resolution_m, grid.origin)
    header = {
        "kind": "grid",
        "layer": layer,
        "full": True,
        **_geometry(geometry),
        "tiles": [{"x": 0, "y": 0, "w": grid.width, "h": grid.height}],
    }
    return pack_frame(header, zlib.compress(grid.cells, level))
