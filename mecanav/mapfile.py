"""Reads and writes ROS map_server maps (YAML + PGM/PNG): the project's one copy.

Semantics follow ROS 1 ``map_server`` (``image_loader.cpp``) and ``map_saver``:

- The YAML names ``image`` (relative to the YAML's folder), ``resolution``
  (m/cell), ``origin`` ``[x, y, yaw]`` (the pose of the lower-left cell),
  ``negate``, ``occupied_thresh``, ``free_thresh`` and optionally ``mode``
  (``trinary`` default, ``scale``, ``raw``).
- A pixel's value ``v`` (mean of its colour channels, 0..255) becomes
  ``p = (255 - v) / 255`` (``v / 255`` when ``negate``); ``p > occupied_thresh``
  is 100, ``p < free_thresh`` is 0, anything between is -1 (trinary) or
  ``int(99 · (p - free) / (occ - free))`` (scale; -1 for a transparent pixel).
  ``raw`` stores ``v`` itself (after negation); values above 100 become -1.
- Image row 0 is the top of the map; :class:`GridMap` row 0 is the bottom
  (y up, as in a ROS ``OccupancyGrid``), so loading flips the rows.
- Saving writes what ``map_saver`` writes: a trinary P5 PGM (0 occupied for
  cells ≥ 65, 254 free for cells ≤ 25, 205 unknown) and the YAML with
  ``negate: 0``, ``occupied_thresh: 0.65``, ``free_thresh: 0.196``; atomically
  (see :func:`save_map`), so a crash mid-save keeps the previous map.

``to_message`` / ``from_message`` convert a :class:`GridMap` to and from the
``OccupancyGrid`` message (same cell order and origin convention).

The YAML is read by PyYAML, so every style map_server's yaml-cpp takes
loads: flat ``key: value`` lines, a block-style ``origin`` list, a flow
mapping, quotes, comments. Two things yaml-cpp does that YAML 1.1 does not
are kept: a number may be written as text (``5e-2``, ``"0.05"``; yaml-cpp
converts a scalar's text when asked for a number), and a key given twice is
refused (map_server would take one of the two silently). PGM (P5 and P2) is
parsed here; PNG needs Pillow (the ``maps`` extra), imported only when a PNG
is read.

Errors::

    MapFileError (ValueError)      -- names the file and the field
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import struct
import tempfile
import warnings
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import yaml

if TYPE_CHECKING:
    from schemas import OccupancyGrid

UNKNOWN = -1
FREE = 0
OCCUPIED = 100


# What a map may declare: bounds checked before anything is allocated.
MAX_MAP_CELLS = 8192 * 8192  # 67 M cells: a 400 m square at 5 cm
MIN_RESOLUTION_M = 0.001
MAX_RESOLUTION_M = 100.0
MAX_ORIGIN_M = 1.0e6
MAX_YAML_BYTES = 1 << 20  # a map's YAML is a few lines


class MapFileError(ValueError):
    """A map file that cannot be read: ``path`` and ``field`` say where."""

    def __init__(self, path: Path | str, field_name: str, reason: str) -> None:
        self.path = str(path)
        self.field = field_name
        self.reason = reason
        super().__init__(f"{self.path}: {field_name}: {reason}")


@dataclass(frozen=True, slots=True)
class MapOrigin:
    """Pose of the lower-left corner of cell (0, 0) in the map frame (m, rad)."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0


@dataclass(frozen=True, slots=True)
class GridMap:
    """An occupancy grid: int8 cells (-1 unknown, 0..100), row 0 at the bottom."""

    cells: np.ndarray
    resolution_m: float
    origin: MapOrigin = field(default_factory=MapOrigin)

    def __post_init__(self) -> None:
        cells = np.array(self.cells, dtype=np.int8, copy=True)
        if cells.ndim != 2:
            raise ValueError(f"GridMap.cells: expected 2-D, got shape {cells.shape}")
        if not (math.isfinite(self.resolution_m) and self.resolution_m > 0):
            raise ValueError(
                f"GridMap.resolution_m: expected > 0, got {self.resolution_m}"
            )
        cells.setflags(write=False)
        object.__setattr__(self, "cells", cells)

    @property
    def height(self) -> int:
        return int(self.cells.shape[0])

    @property
    def width(self) -> int:
        return int(self.cells.shape[1])


class _Yaml:
    """The parsed YAML: values by key, remembering the file for error messages."""

    def __init__(self, path: Path, values: dict[str, object]) -> None:
        self.path = path
        self.values = values

    def get(self, key: str, default: object = None) -> object:
        return self.values.get(key, default)

    def require(self, key: str) -> object:
        if key not in self.values:
            raise MapFileError(self.path, key, "missing key")
        return self.values[key]

    def number(self, key: str, default: float | None = None) -> float:
        value = self.require(key) if default is None else self.get(key, default)
        number = _number(value)
        if number is None:
            raise MapFileError(self.path, key, f"expected a number, got {value!r}")
        return number


_NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


def _number(value: object) -> float | None:
    """``value`` as a number, as yaml-cpp converts a scalar: an int or float,
    or text that spells one (``5e-2``, which YAML 1.1 leaves a string); None
    for anything else (a bool, a list, a word)."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int | float):
        return float(value)
    if isinstance(value, str) and _NUMBER.match(value.strip()):
        return float(value)  # 1e999 and 5000 digits become inf: refused by range
    return None


class _DuplicateKey(yaml.YAMLError):
    def __init__(self, key: object, line: int) -> None:
        super().__init__(f"duplicate key {key!r}")
        self.key = key
        self.line = line


class _MapLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a key given twice (PyYAML keeps the last)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        self.flatten_mapping(node)
        seen: list[object] = []
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise _DuplicateKey(key, key_node.start_mark.line + 1)
            seen.append(key)
        return super().construct_mapping(node, deep=deep)

    def construct_yaml_int(self, node: yaml.ScalarNode) -> int | str:
        """An integer, or its text when it has more digits than Python converts
        (4300): refused as a number where one is expected, not as a crash."""
        try:
            return super().construct_yaml_int(node)
        except ValueError:
            return self.construct_scalar(node)


_MapLoader.add_constructor("tag:yaml.org,2002:int", _MapLoader.construct_yaml_int)


def parse_yaml(text: str, path: Path | str = "<string>") -> dict[str, object]:
    """The top-level mapping of a map_server YAML, in any YAML style; a
    ``MapFileError`` naming the line for text that is no YAML, the key for a
    key given twice."""
    try:
        document = yaml.load(text, Loader=_MapLoader)  # a SafeLoader: no objects
    except _DuplicateKey as err:
        raise MapFileError(
            path, str(err.key), f"duplicate key on line {err.line}"
        ) from err
    except yaml.MarkedYAMLError as err:
        # PyYAML marks where the construct began (context) and where it broke.
        begun, broke = err.context_mark, err.problem_mark
        mark = begun or broke
        where = f"line {mark.line + 1}" if mark else "yaml"
        reason = f"{err.context}, {err.problem}" if err.context else str(err.problem)
        if begun and broke and broke.line != begun.line:
            reason += f" on line {broke.line + 1}"
        raise MapFileError(path, where, f"not valid YAML: {reason}") from err
    except yaml.YAMLError as err:
        raise MapFileError(path, "yaml", f"not valid YAML: {err}") from err
    if document is None:
        return {}
    if not isinstance(document, dict):
        raise MapFileError(
            path,
            "yaml",
            f"expected 'key: value' pairs, got a {type(document).__name__}",
        )
    return document


def _read_pgm(path: Path) -> np.ndarray:
    """Read a P5 (binary) or P2 (ASCII) PGM into uint8 grey values, top row first."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise MapFileError(path, "image", f"cannot read: {exc.strerror}") from exc
    magic = data[:2]
    if magic not in (b"P5", b"P2"):
        raise MapFileError(path, "magic", f"expected P5 or P2, got {magic!r}")
    pos = 2
    header: list[int] = []
    names = ("width", "height", "maxval")
    while len(header) < 3:
        while pos < len(data) and (data[pos : pos + 1].isspace() or data[pos] == 35):
            if data[pos] == 35:  # '#': a comment runs to the end of the line
                end = data.find(b"\n", pos)
                pos = len(data) if end < 0 else end + 1
            else:
                pos += 1
        start = pos
        while pos < len(data) and data[pos : pos + 1].isdigit():
            pos += 1
        if start == pos:
            raise MapFileError(path, names[len(header)], "missing or not a number")
        if pos - start > 9:
            digits = pos - start
            raise MapFileError(
                path, names[len(header)], f"expected at most 9 digits, got {digits}"
            )
        header.append(int(data[start:pos]))
    width, height, maxval = header
    if width <= 0 or height <= 0:
        raise MapFileError(path, "size", f"expected positive, got {width}x{height}")
    _check_size(path, width, height)
    if not 0 < maxval < 65536:
        raise MapFileError(path, "maxval", f"expected 1..65535, got {maxval}")
    count = width * height
    if magic == b"P5":
        pos += 1  # exactly one whitespace byte after maxval
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
        need = count * dtype.itemsize
        body = data[pos : pos + need]
        if len(body) < need:
            raise MapFileError(
                path, "pixels", f"truncated: expected {need} bytes, got {len(body)}"
            )
        grey = np.frombuffer(body, dtype=dtype).astype(np.int64)
    else:
        tokens = data[pos:].split()
        if len(tokens) < count:
            raise MapFileError(
                path, "pixels", f"truncated: expected {count} values, got {len(tokens)}"
            )
        try:
            grey = np.array([int(t) for t in tokens[:count]], dtype=np.int64)
        except ValueError as exc:
            raise MapFileError(path, "pixels", "expected integers") from exc
    if grey.max(initial=0) > maxval:
        raise MapFileError(path, "pixels", f"value above maxval {maxval}")
    if maxval != 255:
        grey = (grey * 255 + maxval // 2) // maxval
    return grey.reshape(height, width)[:, :, None]


# What Pillow raises on a damaged PNG: OSError for most faults, but ValueError
# on a truncated header chunk, SyntaxError on a broken signature, EOFError,
# struct.error and zlib.error deeper in the decoder.
_PNG_DECODE_ERRORS = (
    OSError,
    ValueError,
    SyntaxError,
    EOFError,
    struct.error,
    zlib.error,
)


def _read_png(path: Path) -> np.ndarray:
    """Read a PNG (Pillow) into (rows, cols, channels) uint8, top row first."""
    try:
        from PIL import Image
    except ImportError as exc:
        raise MapFileError(
            path, "image", "PNG maps need Pillow (install mecanav[maps])"
        ) from exc
    try:
        with warnings.catch_warnings():
            # Its size is checked below, against a map's bound, not Pillow's.
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            img: Image.Image = Image.open(path)
        with img:
            _check_size(path, *img.size)  # from the header, before decoding
            if img.mode not in ("L", "LA", "RGB", "RGBA"):
                img = img.convert("RGBA" if "A" in img.getbands() else "RGB")
            pixels = np.asarray(img, dtype=np.uint8)
    except _PNG_DECODE_ERRORS + (Image.DecompressionBombError,) as exc:
        raise MapFileError(path, "image", f"cannot read PNG: {exc}") from exc
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    return pixels.astype(np.int64)


def _check_size(path: Path, width: int, height: int) -> None:
    """Refuse an image whose declared size would not fit in memory as a map,
    before a byte of its pixels is decoded."""
    if width * height > MAX_MAP_CELLS:
        raise MapFileError(
            path,
            "size",
            f"{width} x {height} pixels: expected at most {MAX_MAP_CELLS:,} cells "
            "(a map of 8192 x 8192); coarsen it or crop it",
        )


def _read_image(path: Path) -> np.ndarray:
    if not path.is_file():
        raise MapFileError(path, "image", "image file not found")
    with path.open("rb") as f:
        magic = f.read(8)
    if magic[:2] in (b"P5", b"P2"):
        return _read_pgm(path)
    if magic == b"\x89PNG\r\n\x1a\n":
        return _read_png(path)
    raise MapFileError(path, "image", f"expected a PGM or PNG, got {magic[:4]!r}")


def pixels_to_cells(
    pixels: np.ndarray,
    *,
    negate: bool,
    occupied_thresh: float,
    free_thresh: float,
    mode: str = "trinary",
) -> np.ndarray:
    """map_server's pixel → occupancy rule on (rows, cols, channels) 0..255 values.

    Returns int8 cells in image order (row 0 at the top); see the module docs.
    """
    channels = pixels.shape[2]
    has_alpha = channels in (2, 4)
    # As ROS 1 does: trinary mode averages the alpha channel in with the colours.
    if has_alpha and mode != "trinary":
        colour = pixels[:, :, :-1].mean(axis=2)
        alpha = pixels[:, :, -1]
    else:
        colour = pixels.mean(axis=2)
        alpha = np.full(pixels.shape[:2], 255)
    if negate:
        colour = 255.0 - colour
    if mode == "raw":
        raw = np.floor(colour).astype(np.int64)
        return np.where(raw <= OCCUPIED, raw, UNKNOWN).astype(np.int8)
    occ = (255.0 - colour) / 255.0
    cells = np.full(colour.shape, UNKNOWN, dtype=np.int8)
    if mode == "scale":
        ratio = (occ - free_thresh) / (occupied_thresh - free_thresh)
        scaled = np.trunc(99.0 * ratio).astype(np.int8)
        cells = np.where(alpha < 1, UNKNOWN, scaled).astype(np.int8)
    cells[occ > occupied_thresh] = OCCUPIED
    cells[occ < free_thresh] = FREE
    return cells


_MODES = ("trinary", "scale", "raw")


def load_map(yaml_path: Path | str) -> GridMap:
    """Load a map_server map: its YAML and the image it names."""
    path = Path(yaml_path)
    doc = _Yaml(path, parse_yaml(_read_yaml_text(path), path))

    image = doc.require("image")
    if not isinstance(image, str) or not image or "\0" in image:
        raise MapFileError(path, "image", f"expected a file name, got {image!r}")
    resolution = doc.number("resolution")
    if not MIN_RESOLUTION_M <= resolution <= MAX_RESOLUTION_M:
        raise MapFileError(
            path,
            "resolution",
            f"expected {MIN_RESOLUTION_M} to {MAX_RESOLUTION_M} m per cell, "
            f"got {resolution}",
        )
    given = doc.require("origin")
    numbers = [_number(v) for v in given] if isinstance(given, list) else []
    origin = [v for v in numbers if v is not None and abs(v) <= MAX_ORIGIN_M]
    if len(numbers) != 3 or len(origin) != 3:
        raise MapFileError(
            path,
            "origin",
            f"expected [x, y, yaw], finite and within ±{MAX_ORIGIN_M:g}, got {given!r}",
        )
    negate = doc.require("negate")
    if negate not in (0, 1) and not isinstance(negate, bool):
        raise MapFileError(path, "negate", f"expected 0 or 1, got {negate!r}")
    occ = doc.number("occupied_thresh")
    free = doc.number("free_thresh")
    if not 0.0 <= free < occ <= 1.0:
        raise MapFileError(
            path,
            "free_thresh",
            f"expected 0 <= free_thresh < occupied_thresh <= 1, got {free}, {occ}",
        )
    mode = doc.get("mode", "trinary")
    if mode not in _MODES:
        raise MapFileError(path, "mode", f"expected one of {_MODES}, got {mode!r}")

    image_path = Path(image) if Path(image).is_absolute() else path.parent / image
    pixels = _read_image(image_path)
    cells = pixels_to_cells(
        pixels,
        negate=bool(negate),
        occupied_thresh=occ,
        free_thresh=free,
        mode=str(mode),
    )
    return GridMap(
        cells=cells[::-1],
        resolution_m=resolution,
        origin=MapOrigin(x=float(origin[0]), y=float(origin[1]), yaw=float(origin[2])),
    )


def _read_yaml_text(path: Path) -> str:
    """The YAML's text, refused unread beyond ``MAX_YAML_BYTES``."""
    try:
        with path.open("rb") as f:
            data = f.read(MAX_YAML_BYTES + 1)
    except FileNotFoundError as exc:
        raise MapFileError(path, "yaml", "file not found") from exc
    except (OSError, ValueError) as exc:  # a folder, or a NUL in the path
        raise MapFileError(path, "yaml", f"cannot read: {exc}") from exc
    if len(data) > MAX_YAML_BYTES:
        raise MapFileError(
            path, "yaml", f"expected at most {MAX_YAML_BYTES} bytes of YAML"
        )
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise MapFileError(path, "yaml", f"cannot read: not UTF-8: {exc}") from exc


def cells_to_trinary_pgm_values(
    cells: np.ndarray, *, free_max: int = 25, occupied_min: int = 65
) -> np.ndarray:
    """map_saver's rule: ≤ free_max → 254, ≥ occupied_min → 0, else 205."""
    out = np.full(cells.shape, 205, dtype=np.uint8)
    out[(cells >= 0) & (cells <= free_max)] = 254
    out[cells >= occupied_min] = 0
    return out


def encode_pgm(grey: np.ndarray, comment: str = "") -> bytes:
    """A binary (P5) PGM of uint8 grey values, row 0 written first."""
    rows, cols = grey.shape
    head = "P5\n" + (f"# {comment}\n" if comment else "") + f"{cols} {rows}\n255\n"
    return head.encode("ascii") + np.ascontiguousarray(grey, dtype=np.uint8).tobytes()


def write_atomic(path: Path, data: bytes) -> None:
    """Put ``data`` at ``path`` whole or not at all: a temporary file in the
    same folder, fsynced, renamed over ``path``, and the folder fsynced so the
    rename itself survives a power cut.
    """
    fd, tmp_name = tempfile.mkstemp(
        dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"
    )
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp_name, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp_name)
        raise
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def _referenced_image(yaml_path: Path) -> str | None:
    """The image name the map at ``yaml_path`` uses now (None: no readable map)."""
    try:
        image = parse_yaml(_read_yaml_text(yaml_path), yaml_path).get("image")
    except MapFileError:
        return None
    return image if isinstance(image, str) else None


def save_map(
    grid: GridMap,
    stem_path: Path | str,
    *,
    free_max: int = 25,
    occupied_min: int = 65,
) -> tuple[Path, Path]:
    """Write ``<stem>.yaml`` and its image as ``map_saver -f <stem>`` does, atomically.

    A crash at any moment leaves either the previous map or the new one,
    never a mix: the image goes to the name the current YAML does *not* use
    (``<stem>.pgm``, or ``<stem>.1.pgm`` when the YAML names ``<stem>.pgm``),
    each file is written whole (temporary file, fsync, rename), and the YAML,
    the commit point, is renamed in last. The previous image is deleted after.

    Returns the paths written: ``(yaml_path, image_path)``.
    """
    stem = Path(stem_path)
    yaml_path = stem.with_name(stem.name + ".yaml")
    names = (stem.name + ".pgm", stem.name + ".1.pgm")
    current = _referenced_image(yaml_path)
    image_path = stem.with_name(names[1] if current == names[0] else names[0])
    grey = cells_to_trinary_pgm_values(
        grid.cells, free_max=free_max, occupied_min=occupied_min
    )
    comment = f"CREATOR: map_saver.cpp {grid.resolution_m:.3f} m/pix"
    write_atomic(image_path, encode_pgm(grey[::-1], comment))
    o = grid.origin
    text = (
        f"image: {image_path.name}\n"
        f"resolution: {grid.resolution_m:f}\n"
        f"origin: [{o.x:f}, {o.y:f}, {o.yaw:f}]\n"
        "negate: 0\n"
        "occupied_thresh: 0.65\n"
        "free_thresh: 0.196\n\n"
    )
    write_atomic(yaml_path, text.encode("utf-8"))
    if current in names and current != image_path.name:
        with contextlib.suppress(FileNotFoundError):
            stem.with_name(current).unlink()
    return yaml_path, image_path


def to_message(
    grid: GridMap, stamp_ns: int = 0, frame_id: str = "map"
) -> OccupancyGrid:
    """The grid as an ``OccupancyGrid`` message."""
    from schemas import OccupancyGrid, Pose2D

    o = grid.origin
    return OccupancyGrid.from_array(
        grid.cells,
        stamp_ns=stamp_ns,
        frame_id=frame_id,
        resolution_m=grid.resolution_m,
        origin=Pose2D(x=o.x, y=o.y, yaw=o.yaw),
    )


def from_message(message: OccupancyGrid) -> GridMap:
    """The grid an ``OccupancyGrid`` message carries."""
    o = message.origin
    return GridMap(
        cells=message.cells_array,
        resolution_m=message.resolution_m,
        origin=MapOrigin(x=o.x, y=o.y, yaw=o.yaw),
    )
