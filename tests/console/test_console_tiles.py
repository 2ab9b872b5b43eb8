"""Map tiles: the whole grid once, then only the tiles that changed."""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from schemas import OccupancyGrid, OccupancyGridUpdate, Pose2D
from services.console.core import GridLayer, GridMismatch, grid_frame
from services.console.core.frames import unpack_frame


def grid(cells: np.ndarray, **fields) -> OccupancyGrid:
    return OccupancyGrid.from_array(cells, frame_id="map", **fields)


def unknown(height: int, width: int) -> np.ndarray:
    return np.full((height, width), -1, np.int8)


def test_the_first_grid_is_sent_whole():
    layer = GridLayer(64)
    change = layer.replace(grid(unknown(100, 130)))
    assert change.full
    assert [(t.x, t.y, t.width, t.height) for t in change.tiles] == [(0, 0, 130, 100)]


def test_an_unchanged_grid_sends_nothing():
    layer = GridLayer(64)
    layer.replace(grid(unknown(128, 128)))
    change = layer.replace(grid(unknown(128, 128)))
    assert not change.full and change.tiles == []


def test_one_changed_cell_sends_the_one_tile_that_holds_it():
    layer = GridLayer(64)
    cells = unknown(256, 256)
    layer.replace(grid(cells))
    cells = cells.copy()
    cells[130, 70] = 100  # row 130 -> tile row 2, column 70 -> tile column 1
    change = layer.replace(grid(cells))
    assert [(t.x, t.y, t.width, t.height) for t in change.tiles] == [(64, 128, 64, 64)]
    tile = change.tiles[0]
    assert tile.cells[130 - 128, 70 - 64] == 100
    assert (tile.cells == 100).sum() == 1


def test_tiles_at_the_ragged_edge_are_cut_to_the_grid():
    layer = GridLayer(64)
    cells = unknown(100, 130)
    layer.replace(grid(cells))
    cells = cells.copy()
    cells[99, 129] = 0
    (tile,) = layer.replace(grid(cells)).tiles
    assert (tile.x, tile.y, tile.width, tile.height) == (128, 64, 2, 36)


def test_a_grid_of_another_size_or_origin_is_sent_whole_again():
    layer = GridLayer(64)
    layer.replace(grid(unknown(64, 64)))
    assert layer.replace(grid(unknown(64, 128))).full
    assert layer.replace(grid(unknown(64, 128), origin=Pose2D(x=1.0))).full


def test_an_update_rectangle_changes_the_tiles_it_overlaps():
    layer = GridLayer(64)
    layer.replace(grid(unknown(256, 256)))
    patch = np.zeros((10, 80), np.int8)  # columns 60..139 of rows 5..14
    update = OccupancyGridUpdate(x=60, y=5, width=80, height=10, cells=patch.tobytes())
    change = layer.patch(update)
    assert sorted((t.x, t.y) for t in change.tiles) == [(0, 0), (64, 0), (128, 0)]
    assert (layer.cells[5:15, 60:140] == 0).all()
    assert (layer.cells[15:, :] == -1).all()
    middle = next(t for t in change.tiles if t.x == 64)
    assert (middle.cells[5:15, :] == 0).all() and (middle.cells[15:, :] == -1).all()


def test_an_update_outside_the_grid_is_refused_with_its_place():
    layer = GridLayer(64)
    layer.replace(grid(unknown(64, 64)))
    update = OccupancyGridUpdate(x=60, y=0, width=10, height=1, cells=bytes(10))
    with pytest.raises(GridMismatch, match=r"inside the 64 x 64 grid.*at \(60, 0\)"):
        layer.patch(update)


def test_an_update_before_any_grid_is_refused():
    with pytest.raises(GridMismatch, match="before any grid"):
        GridLayer(64).patch(OccupancyGridUpdate(width=1, height=1, cells=bytes(1)))


def test_the_layer_keeps_its_own_copy_of_the_grid():
    layer = GridLayer(64)
    cells = unknown(64, 64)
    message = grid(cells)
    layer.replace(message)
    assert not layer.cells.flags.writeable
    assert (message.cells_array == -1).all()


def test_a_grid_frame_carries_the_geometry_and_the_deflated_tiles():
    layer = GridLayer(64)
    cells = unknown(128, 128)
    layer.replace(grid(cells, resolution_m=0.05, origin=Pose2D(x=-3.2, y=1.0)))
    cells = cells.copy()
    cells[0, 0] = 100
    cells[127, 127] = 50
    change = layer.replace(grid(cells, resolution_m=0.05, origin=Pose2D(x=-3.2, y=1.0)))
    frame = unpack_frame(grid_frame("map", layer.geometry, change, level=1))
    header = frame.header
    assert header["kind"] == "grid" and header["layer"] == "map" and not header["full"]
    assert header["origin"] == {"x": -3.2, "y": 1.0, "yaw": 0.0}
    assert header["tiles"] == [
        {"x": 0, "y": 0, "w": 64, "h": 64},
        {"x": 64, "y": 64, "w": 64, "h": 64},
    ]
    raw = np.frombuffer(zlib.decompress(frame.payload), np.int8)
    first, second = raw[:4096].reshape(64, 64), raw[4096:].reshape(64, 64)
    assert first[0, 0] == 100 and second[63, 63] == 50


def test_a_2048_square_map_of_mostly_unknown_cells_deflates_small():
    layer = GridLayer(64)
    cells = unknown(2048, 2048)
    cells[900:1100, 900:1100] = 0
    change = layer.replace(grid(cells))
    frame = grid_frame("map", layer.geometry, change, level=1)
    assert len(frame) < 2048 * 2048 / 50
