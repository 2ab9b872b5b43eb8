"""Built-in worlds and world files: a map_server map, a start pose, extra obstacles.

A world file is TOML::

    map = "lab.yaml"                 # map_server YAML, relative to this file
    [start]                          # robot start pose, metres / radians
    x = 1.0
    y = 1.0
    yaw = 0.0
    [[boxes]]                        # x, y, length_m, width_m, yaw
    [[circles]]                      # x, y, radius_m
    [[moving_boxes]]                 # waypoints, length_m, width_m, speed_m_s,
                                     # yaw, closed, yields (waits rather than
                                     # come within yield_gap_m of the robot)

Errors::

    WorldFileError (ValueError)   -- names the file and the field
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import msgspec
from msgspec import Meta

from mecanav.mapfile import GridMap, MapFileError, load_map
from mecanav.se2 import Pose2
from mecanav.settings import Positive, Section

from ..core import Box, Circle, MovingBox, World, WorldError

HERE = Path(__file__).resolve().parent


class WorldFileError(ValueError):
    """A world file that cannot be used: ``path`` and ``field`` say where."""

    def __init__(self, path: Path | str, field_name: str, reason: str) -> None:
        self.path = str(path)
        self.field = field_name
        self.reason = reason
        super().__init__(f"{self.path}: {field_name}: {reason}")


class StartSpec(Section, frozen=True, kw_only=True):
    x: float
    y: float
    yaw: float = 0.0


class BoxSpec(Section, frozen=True, kw_only=True):
    x: float
    y: float
    length_m: Positive
    width_m: Positive
    yaw: float = 0.0


class CircleSpec(Section, frozen=True, kw_only=True):
    x: float
    y: float
    radius_m: Positive


class MovingBoxSpec(Section, frozen=True, kw_only=True):
    waypoints: Annotated[list[tuple[float, float]], Meta(min_length=1)]
    length_m: Positive
    width_m: Positive
    speed_m_s: Annotated[float, Meta(ge=0.0)]
    yaw: float = 0.0
    closed: bool = False
    yields: bool = False
    yield_gap_m: Annotated[float, Meta(ge=0.0)] = 0.1


class WorldFile(Section, frozen=True, kw_only=True):
    """The decoded world file."""

    map: str
    start: StartSpec
    boxes: list[BoxSpec] = []
    circles: list[CircleSpec] = []
    moving_boxes: list[MovingBoxSpec] = []


@dataclass(frozen=True, slots=True)
class LoadedWorld:
    """A world ready to simulate: its name, file, map, start pose and World."""

    name: str
    path: Path
    grid: GridMap
    start: Pose2
    world: World


def list_worlds() -> list[str]:
    """Names of the built-in worlds, sorted."""
    return sorted(p.stem for p in HERE.glob("*.toml"))


def describe_world(name_or_path: str | Path) -> str:
    """The world file's leading comment, joined into one line."""
    lines = []
    for line in world_path(name_or_path).read_text().splitlines():
        if not line.startswith("#"):
            break
        lines.append(line.lstrip("#").strip())
    return " ".join(lines)


def world_path(name_or_path: str | Path) -> Path:
    """A built-in world's file, or the given path when it is a file."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.is_file():
        return path
    builtin = HERE / f"{name_or_path}.toml"
    if not builtin.is_file():
        raise WorldFileError(
            path,
            "world",
            f"not a file and not a built-in world (expected one of {list_worlds()})",
        )
    return builtin


_AT = re.compile(r" - at `\$\.?(?P<field>[^`]*)`$")
_NAMED = re.compile(r"(?:missing required|unknown) field `(?P<name>[^`]*)`")


def read_world_file(path: Path) -> WorldFile:
    """Decode and validate a world file; errors name the file and the field."""
    try:
        data = path.read_bytes()
    except FileNotFoundError as exc:
        raise WorldFileError(path, "world", "file not found") from exc
    try:
        return msgspec.toml.decode(data, type=WorldFile)
    except msgspec.ValidationError as exc:
        message = str(exc)
        match = _AT.search(message)
        where = match.group("field") if match else ""
        reason = message[: match.start()] if match else message
        named = _NAMED.search(reason)
        if named:
            where = f"{where}.{named.group('name')}" if where else named.group("name")
        raise WorldFileError(path, where or "world", reason) from exc
    except (msgspec.DecodeError, ValueError) as exc:
        # tomllib lets ValueError through for an integer of over 4300 digits.
        raise WorldFileError(path, "toml", str(exc)) from exc


def _map_of(path: Path, spec) -> Path:
    """The map file the world file at ``path`` names (relative to it)."""
    map_path = Path(spec.map)
    return map_path if map_path.is_absolute() else path.parent / map_path


def world_map_path(name_or_path: str | Path) -> Path:
    """The map file a world is built on (its true map)."""
    path = world_path(name_or_path)
    return _map_of(path, read_world_file(path))


def load_world(name_or_path: str | Path, *, solid_min: int = 50) -> LoadedWorld:
    """Load a built-in world by name, or a world file by path."""
    path = world_path(name_or_path)
    spec = read_world_file(path)
    map_path = _map_of(path, spec)
    try:
        grid = load_map(map_path)
    except MapFileError as exc:
        raise WorldFileError(path, "map", str(exc)) from exc
    try:
        moving = [
            MovingBox(
                waypoints=tuple((float(a), float(b)) for a, b in m.waypoints),
                length_m=m.length_m,
                width_m=m.width_m,
                speed_m_s=m.speed_m_s,
                yaw=m.yaw,
                closed=m.closed,
                yields=m.yields,
                yield_gap_m=m.yield_gap_m,
            )
            for m in spec.moving_boxes
        ]
    except WorldError as exc:
        raise WorldFileError(path, "moving_boxes", str(exc)) from exc
    world = World(
        grid,
        boxes=[
            Box(x=b.x, y=b.y, length_m=b.length_m, width_m=b.width_m, yaw=b.yaw)
            for b in spec.boxes
        ],
        circles=[Circle(x=c.x, y=c.y, radius_m=c.radius_m) for c in spec.circles],
        moving=moving,
        solid_min=solid_min,
    )
    start = Pose2(x=spec.start.x, y=spec.start.y, yaw=spec.start.yaw)
    return LoadedWorld(name=path.stem, path=path, grid=grid, start=start, world=world)
