"""A grid layer held as last sent, and which square tiles of it changed."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from schemas import OccupancyGrid, OccupancyGridUpdate, Pose2D
from services.console.core.errors import GridMismatch


@dataclass(frozen=True)
class Tile:
    """A rectangle of cells: column ``x``, row ``y`` (row 0 = lowest y)."""

    x: int
    y: int
    cells: np.ndarray
    """``(height, width)`` int8, a copy owned by the tile."""

    @property
    def width(self) -> int:
        return self.cells.shape[1]

    @property
    def height(self) -> int:
        return self.cells.shape[0]


@dataclass(frozen=True)
class GridChange:
    """What to send after a grid message: the whole grid, or changed tiles."""

    full: bool
    tiles: list[Tile]


@dataclass(frozen=True)
class GridGeometry:
    width: int
    height: int
    resolution_m: float
    origin: Pose2D


class GridLayer:
    """One grid (the map or the global costmap) as the browsers hold it.

    Parameters
    ----------
    tile_cells:
        Side of the square tiles changes are cut into, cells.
    """

    def __init__(self, tile_cells: int) -> None:
        self.tile_cells = tile_cells
        self.geometry: GridGeometry | None = None
        self._cells: np.ndarray | None = None

    @property
    def cells(self) -> np.ndarray | None:
        """The grid held, ``(height, width)`` int8 (read-only view)."""
        if self._cells is None:
            return None
        view = self._cells.view()
        view.flags.writeable = False
        return view

    def snapshot(self) -> GridChange | None:
        """The whole grid held, for a page that has none (None before a grid)."""
        if self._cells is None:
            return None
        return GridChange(full=True, tiles=[Tile(0, 0, self._cells.copy())])

    def replace(self, grid: OccupancyGrid) -> GridChange:
        """Take a whole new grid; the tiles that differ from the one held.

        A grid of another size, resolution or origin is sent whole.
        """
        cells = grid.cells_array
        geometry = GridGeometry(grid.width, grid.height, grid.resolution_m, grid.origin)
        if self._cells is None or geometry != self.geometry:
            self.geometry = geometry
            self._cells = cells.copy()
            return GridChange(full=True, tiles=[Tile(0, 0, self._cells.copy())])
        tiles = self._changed_tiles(cells, 0, 0)
        self._cells[...] = cells
        return GridChange(full=False, tiles=tiles)

    def patch(self, update: OccupancyGridUpdate) -> GridChange:
        """Write a changed rectangle into the grid; the tiles it altered."""
        if self._cells is None:
            raise GridMismatch(
                f"an update at ({update.x}, {update.y}) came before any grid"
            )
        height, width = self._cells.shape
        if (
            update.x < 0
            or update.y < 0
            or update.x + update.width > width
            or update.y + update.height > height
        ):
            raise GridMismatch(
                f"expected an update inside the {width} x {height} grid, got "
                f"{update.width} x {update.height} cells at ({update.x}, {update.y})"
            )
        try:
            patch = update.cells_array
        except ValueError as err:
            raise GridMismatch(
                f"update of {update.width} x {update.height} cells at "
                f"({update.x}, {update.y}) carries {len(update.cells)} bytes"
            ) from err
        tiles = self._changed_tiles(patch, update.x, update.y)
        rows = slice(update.y, update.y + update.height)
        cols = slice(update.x, update.x + update.width)
        self._cells[rows, cols] = patch
        return GridChange(full=False, tiles=tiles)

    def _changed_tiles(self, patch: np.ndarray, x0: int, y0: int) -> list[Tile]:
        """Tiles of the tile grid that ``patch`` (placed at x0, y0) changes.

        Each tile comes back whole, with the patch written in, so a browser can
        overwrite its copy tile by tile.
        """
        assert self._cells is not None
        t = self.tile_cells
        height, width = self._cells.shape
        ph, pw = patch.shape
        if ph == 0 or pw == 0:
            return []
        # Work on the tile-aligned window around the patch only.
        wx0, wy0 = (x0 // t) * t, (y0 // t) * t
        wx1 = min(width, -(-(x0 + pw) // t) * t)
        wy1 = min(height, -(-(y0 + ph) // t) * t)
        window = self._cells[wy0:wy1, wx0:wx1].copy()
        old = window.copy()
        window[y0 - wy0 : y0 - wy0 + ph, x0 - wx0 : x0 - wx0 + pw] = patch
        changed = window != old
        rows, cols = -(-changed.shape[0] // t), -(-changed.shape[1] // t)
        padded = np.zeros((rows * t, cols * t), dtype=bool)
        padded[: changed.shape[0], : changed.shape[1]] = changed
        per_tile = padded.reshape(rows, t, cols, t).any(axis=(1, 3))
        tiles = []
        for r, c in zip(*np.nonzero(per_tile), strict=True):
            ys, xs = int(r) * t, int(c) * t
            block = window[ys : ys + t, xs : xs + t].copy()
            tiles.append(Tile(wx0 + xs, wy0 + ys, block))
        return tiles
