"""Draws the built-in worlds' maps (map_server YAML + PGM) deterministically.

Run ``python -m services.sim.worlds.generate [DIR]`` to rewrite them; a test
checks that regenerating gives the committed bytes. Walls are 0.1 m thick,
cells 0.05 m; outside the outer walls is unknown, as ``map_saver`` leaves it.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from mecanav.mapfile import GridMap, MapOrigin, save_map

RESOLUTION_M = 0.05
WALL_M = 0.1
MARGIN_M = 0.5


class Canvas:
    """A map being drawn: world-metre rectangles painted onto int8 cells."""

    def __init__(self, width_m: float, height_m: float) -> None:
        cols = round((width_m + 2 * MARGIN_M) / RESOLUTION_M)
        rows = round((height_m + 2 * MARGIN_M) / RESOLUTION_M)
        self.cells = np.full((rows, cols), -1, dtype=np.int8)
        self.origin = MapOrigin(x=-MARGIN_M, y=-MARGIN_M, yaw=0.0)
        self._cx = self.origin.x + (np.arange(cols) + 0.5) * RESOLUTION_M
        self._cy = self.origin.y + (np.arange(rows) + 0.5) * RESOLUTION_M
        self.fill(-WALL_M, -WALL_M, width_m + WALL_M, height_m + WALL_M, 100)
        self.fill(0.0, 0.0, width_m, height_m, 0)

    def fill(self, x0: float, y0: float, x1: float, y1: float, value: int) -> None:
        """Paint the cells whose centres lie in [x0, x1] × [y0, y1]."""
        cols = (self._cx >= x0) & (self._cx <= x1)
        rows = (self._cy >= y0) & (self._cy <= y1)
        self.cells[np.ix_(rows, cols)] = value

    def solid(self, x0: float, y0: float, x1: float, y1: float) -> None:
        self.fill(x0, y0, x1, y1, 100)

    def wall_x(self, y: float, x0: float, x1: float, doors: tuple[float, ...] = ()):
        """A horizontal wall at ``y`` from ``x0`` to ``x1`` with 0.9 m doorways."""
        self.solid(x0, y - WALL_M / 2, x1, y + WALL_M / 2)
        for d in doors:
            self.fill(d - 0.45, y - WALL_M, d + 0.45, y + WALL_M, 0)

    def wall_y(self, x: float, y0: float, y1: float, doors: tuple[float, ...] = ()):
        """A vertical wall at ``x`` from ``y0`` to ``y1`` with 0.9 m doorways."""
        self.solid(x - WALL_M / 2, y0, x + WALL_M / 2, y1)
        for d in doors:
            self.fill(x - WALL_M, d - 0.45, x + WALL_M, d + 0.45, 0)

    def grid(self) -> GridMap:
        return GridMap(cells=self.cells, resolution_m=RESOLUTION_M, origin=self.origin)


def lab() -> GridMap:
    """The seed's test lab, about 8 × 6 m: a central table to drive round, benches."""
    c = Canvas(8.0, 6.0)
    c.solid(2.8, 2.4, 5.2, 3.6)  # the central table the seed drove around
    c.solid(0.6, 5.3, 3.6, 6.0)  # bench along the far wall
    c.solid(7.3, 1.0, 8.0, 4.0)  # bench along the right wall
    c.solid(0.0, 2.2, 0.5, 3.4)  # cabinet
    c.solid(6.2, 0.0, 7.0, 0.4)  # bin by the door
    return c.grid()


def flat() -> GridMap:
    """A small flat, 10 × 7 m: living room, bedroom, kitchen, bathroom, hall."""
    c = Canvas(10.0, 7.0)
    c.wall_x(4.0, 0.0, 10.0, doors=(2.0, 5.3, 8.0))
    c.wall_y(6.0, 0.0, 4.0, doors=(2.0,))
    c.wall_y(4.0, 4.0, 7.0)
    c.wall_y(6.5, 4.0, 7.0, doors=(5.5,))
    c.solid(0.3, 0.3, 2.3, 1.2)  # sofa
    c.solid(3.0, 1.8, 4.2, 2.6)  # coffee table
    c.solid(7.5, 0.0, 9.5, 1.6)  # bed
    c.solid(0.0, 6.4, 3.5, 7.0)  # kitchen counter
    c.solid(4.1, 6.2, 4.9, 7.0)  # bath tub end
    c.solid(9.4, 5.0, 10.0, 6.5)  # hall wardrobe
    return c.grid()


def office_loop() -> GridMap:
    """An office floor with a 1.2 m corridor round a block: a ~30 m loop."""
    c = Canvas(11.0, 6.5)
    c.solid(1.2, 1.2, 9.8, 5.3)  # offices (closed doors)
    for x in (3.0, 5.5, 8.0):
        c.solid(x, 0.0, x + 0.3, 0.2)  # pillars on the outer wall
        c.solid(x, 6.3, x + 0.3, 6.5)
    c.solid(0.0, 2.8, 0.25, 3.7)  # a printer alcove fills part of the west side
    return c.grid()


def warehouse() -> GridMap:
    """A 14 × 8 m warehouse: three racks and cluttered aisles between them."""
    c = Canvas(14.0, 8.0)
    for y0 in (1.6, 3.9, 6.2):
        c.solid(2.0, y0, 12.0, y0 + 0.8)
    # Pallets and boxes left in the aisles (fixed positions, not random).
    for x0, y0, w, h in (
        (3.0, 0.3, 1.0, 0.8),
        (6.5, 2.7, 0.8, 0.6),
        (9.0, 2.9, 0.6, 0.6),
        (4.5, 5.0, 1.2, 0.6),
        (10.5, 5.1, 0.6, 0.8),
        (7.5, 7.2, 1.2, 0.8),
        (12.8, 3.5, 0.8, 1.2),
    ):
        c.solid(x0, y0, x0 + w, y0 + h)
    return c.grid()


MAPS: dict[str, Callable[[], GridMap]] = {
    "lab": lab,
    "flat": flat,
    "office_loop": office_loop,
    "warehouse": warehouse,
}


def generate(out_dir: Path) -> list[Path]:
    """Write every built-in map into ``out_dir``; returns the files written."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for name, draw in MAPS.items():
        yaml_path, image_path = save_map(draw(), out_dir / name)
        written += [yaml_path, image_path]
    return written


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else Path(__file__).resolve().parent
    generate(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
