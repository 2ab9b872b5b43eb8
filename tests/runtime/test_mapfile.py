"""mecanav.mapfile: ROS map_server semantics (ROS 1 image_loader.cpp, map_saver.cpp)."""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest

from mecanav.mapfile import (
    GridMap,
    MapFileError,
    MapOrigin,
    from_message,
    load_map,
    parse_yaml,
    save_map,
    to_message,
)

SEED_YAML = """image: map.pgm
resolution: 0.050000
origin: [-51.224998, -51.224998, 0.000000]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
"""


def _pgm(rows: list[list[int]]) -> bytes:
    h, w = len(rows), len(rows[0])
    return f"P5\n# test\n{w} {h}\n255\n".encode() + bytes(v for r in rows for v in r)


def _write(tmp_path, yaml_text: str, image: bytes, name: str = "map.pgm"):
    (tmp_path / name).write_bytes(image)
    path = tmp_path / "map.yaml"
    path.write_text(yaml_text)
    return path


def test_seed_yaml_loads_with_trinary_values_and_row_flip(tmp_path):
    # Top image row: occupied, free; bottom row: unknown, free.
    path = _write(tmp_path, SEED_YAML, _pgm([[0, 254], [205, 255]]))
    grid = load_map(path)
    assert grid.resolution_m == pytest.approx(0.05)
    assert grid.origin == MapOrigin(x=-51.224998, y=-51.224998, yaw=0.0)
    # GridMap row 0 is the bottom of the image.
    np.testing.assert_array_equal(grid.cells, [[-1, 0], [100, 0]])
    assert grid.cells.dtype == np.int8


def test_threshold_boundaries_follow_strict_comparisons(tmp_path):
    # p = (255 - v)/255: v=89 -> p=0.651 (occupied), v=90 -> 0.647 (unknown),
    # v=205 -> 0.196 (not < 0.196: unknown), v=206 -> 0.192 (free).
    path = _write(tmp_path, SEED_YAML, _pgm([[89, 90, 205, 206]]))
    np.testing.assert_array_equal(load_map(path).cells, [[100, -1, -1, 0]])


def test_negate_reads_white_as_occupied(tmp_path):
    text = SEED_YAML.replace("negate: 0", "negate: 1")
    path = _write(tmp_path, text, _pgm([[0, 254, 128]]))
    np.testing.assert_array_equal(load_map(path).cells, [[0, 100, -1]])


def test_scale_mode_interpolates_between_thresholds(tmp_path):
    text = SEED_YAML + "mode: scale\n"
    # v=128 -> p=127/255=0.49804; 99*(0.49804-0.196)/(0.65-0.196) = 65.9 -> 65.
    path = _write(tmp_path, text, _pgm([[128, 0, 255]]))
    np.testing.assert_array_equal(load_map(path).cells, [[65, 100, 0]])


def test_raw_mode_stores_the_pixel_value(tmp_path):
    text = SEED_YAML + "mode: raw\n"
    path = _write(tmp_path, text, _pgm([[0, 42, 100, 101, 255]]))
    np.testing.assert_array_equal(load_map(path).cells, [[0, 42, 100, -1, -1]])


def test_ascii_p2_reads_like_p5(tmp_path):
    p2 = b"P2\n# ascii\n3 1\n255\n0 254\n205\n"
    path = _write(tmp_path, SEED_YAML, p2)
    np.testing.assert_array_equal(load_map(path).cells, [[100, 0, -1]])


def test_png_map_loads_through_pillow(tmp_path):
    pil = pytest.importorskip("PIL.Image")
    img = pil.fromarray(np.array([[0, 254], [205, 254]], dtype=np.uint8), mode="L")
    img.save(tmp_path / "map.png")
    path = tmp_path / "map.yaml"
    path.write_text(SEED_YAML.replace("map.pgm", "map.png"))
    np.testing.assert_array_equal(load_map(path).cells, [[-1, 0], [100, 0]])


def test_save_then_load_round_trips_trinary_cells(tmp_path):
    cells = np.array([[0, 100, -1], [10, 70, 50]], dtype=np.int8)
    grid = GridMap(cells=cells, resolution_m=0.05, origin=MapOrigin(x=-1.5, y=2.0))
    yaml_path, pgm_path = save_map(grid, tmp_path / "out")
    assert yaml_path.name == "out.yaml" and pgm_path.name == "out.pgm"
    data = pgm_path.read_bytes()
    assert data.startswith(b"P5\n# CREATOR: map_saver.cpp 0.050 m/pix\n3 2\n255\n")
    # Top image row is the grid's last row: 10 -> free 254, 70 -> 0, 50 -> 205.
    assert data[-6:] == bytes([254, 0, 205, 254, 0, 205])
    assert parse_yaml(yaml_path.read_text())["free_thresh"] == 0.196
    back = load_map(yaml_path)
    np.testing.assert_array_equal(back.cells, [[0, 100, -1], [0, 100, -1]])
    assert back.origin == grid.origin


def test_grid_map_cells_are_a_read_only_copy():
    cells = np.zeros((2, 2), dtype=np.int8)
    grid = GridMap(cells=cells, resolution_m=0.1)
    cells[0, 0] = 100
    assert grid.cells[0, 0] == 0
    with pytest.raises(ValueError):
        grid.cells[0, 0] = 1


@pytest.mark.parametrize(
    ("yaml_text", "field"),
    [
        (SEED_YAML.replace("resolution: 0.050000\n", ""), "resolution"),
        (SEED_YAML.replace("0.050000", "fine"), "resolution"),
        (SEED_YAML.replace("[-51.224998, -51.224998, 0.000000]", "[1, 2]"), "origin"),
        (SEED_YAML.replace("negate: 0", "negate: 2"), "negate"),
        (SEED_YAML.replace("free_thresh: 0.196", "free_thresh: 0.9"), "free_thresh"),
        (SEED_YAML + "mode: fuzzy\n", "mode"),
        (SEED_YAML.replace("image: map.pgm\n", ""), "image"),
        # Values that are numbers but no map: nothing is allocated for them.
        (SEED_YAML.replace("0.050000", "1e-300"), "resolution"),
        (SEED_YAML.replace("0.050000", "9" * 5000), "resolution"),
        (SEED_YAML.replace("-51.224998, -51.224998", "1e999, 0"), "origin"),
        (SEED_YAML.replace("-51.224998, -51.224998", "1e7, 0"), "origin"),
    ],
)
def test_broken_yaml_names_file_and_field(tmp_path, yaml_text, field):
    path = _write(tmp_path, yaml_text, _pgm([[0]]))
    with pytest.raises(MapFileError) as err:
        load_map(path)
    assert err.value.field == field
    assert str(path) in str(err.value) and field in str(err.value)


def test_missing_image_is_reported_with_its_path(tmp_path):
    path = tmp_path / "map.yaml"
    path.write_text(SEED_YAML)
    with pytest.raises(MapFileError, match=r"map\.pgm: image: image file not found"):
        load_map(path)


def test_truncated_pgm_is_reported(tmp_path):
    path = _write(tmp_path, SEED_YAML, b"P5\n4 4\n255\n" + bytes(10))
    with pytest.raises(MapFileError, match=r"pixels: truncated: expected 16 bytes"):
        load_map(path)


def test_a_pgm_header_number_of_5000_digits_is_refused_by_field(tmp_path):
    path = _write(tmp_path, SEED_YAML, b"P5\n" + b"9" * 5000 + b" 4\n255\n")
    with pytest.raises(MapFileError, match=r"width: expected at most 9 digits"):
        load_map(path)


def test_an_image_declaring_more_cells_than_a_map_may_have_is_refused_unread(
    tmp_path,
):
    # 13 000 x 13 000 pixels in a small file: a PNG whose IHDR says so, a
    # PGM whose header says so. Decoding either took 8.8 GB before.
    path = _write(tmp_path, SEED_YAML, b"P5\n13000 13000\n255\n" + bytes(64))
    with pytest.raises(MapFileError, match=r"size: 13000 x 13000 pixels: expected"):
        load_map(path)
    pytest.importorskip("PIL")
    ihdr = struct.pack(">IIBBBBB", 13_000, 13_000, 8, 0, 0, 0, 0)
    chunk = struct.pack(">I", len(ihdr)) + b"IHDR" + ihdr
    chunk += struct.pack(">I", zlib.crc32(b"IHDR" + ihdr))
    body = zlib.compress(bytes(13_001) * 64)
    idat = struct.pack(">I", len(body)) + b"IDAT" + body
    idat += struct.pack(">I", zlib.crc32(b"IDAT" + body))
    png = b"\x89PNG\r\n\x1a\n" + chunk + idat
    path = _write(tmp_path, SEED_YAML.replace("map.pgm", "map.png"), png, "map.png")
    with pytest.raises(MapFileError, match=r"size: 13000 x 13000 pixels: expected"):
        load_map(path)


def test_pgm_without_size_is_reported(tmp_path):
    path = _write(tmp_path, SEED_YAML, b"P5\n# only a comment\n")
    with pytest.raises(MapFileError, match="width"):
        load_map(path)


def test_yaml_line_without_colon_is_reported_with_line_number(tmp_path):
    with pytest.raises(MapFileError, match="line 2"):
        parse_yaml("image: a.pgm\nresolution 0.05\n", "x.yaml")


def test_sixteen_bit_pgm_is_scaled_to_eight_bits(tmp_path):
    # maxval 65535, big-endian samples: 0 -> occupied, 65535 -> free.
    body = b"P5\n2 1\n65535\n" + bytes([0x00, 0x00, 0xFF, 0xFF])
    path = _write(tmp_path, SEED_YAML, body)
    np.testing.assert_array_equal(load_map(path).cells, [[100, 0]])


def test_pgm_header_comments_between_fields_are_skipped(tmp_path):
    body = b"P5\n# made by hand\n2 # width\n# height next\n1\n255\n" + bytes([0, 254])
    path = _write(tmp_path, SEED_YAML, body)
    np.testing.assert_array_equal(load_map(path).cells, [[100, 0]])


def test_scale_mode_marks_transparent_pixels_unknown(tmp_path):
    pil = pytest.importorskip("PIL.Image")
    rgba = np.array([[[128, 128, 128, 255], [128, 128, 128, 0]]], dtype=np.uint8)
    pil.fromarray(rgba, mode="RGBA").save(tmp_path / "map.png")
    path = tmp_path / "map.yaml"
    path.write_text(SEED_YAML.replace("map.pgm", "map.png") + "mode: scale\n")
    np.testing.assert_array_equal(load_map(path).cells, [[65, -1]])


def test_grid_map_round_trips_through_the_occupancy_grid_message():
    cells = np.array([[0, 100, -1], [50, 0, 0]], dtype=np.int8)
    grid = GridMap(
        cells=cells, resolution_m=0.1, origin=MapOrigin(x=1.0, y=-2.0, yaw=0.5)
    )
    message = to_message(grid, stamp_ns=7)
    assert (message.width, message.height, message.stamp_ns) == (3, 2, 7)
    assert message.frame_id == "map" and message.origin.yaw == 0.5
    back = from_message(message)
    np.testing.assert_array_equal(back.cells, cells)
    assert back.origin == grid.origin and back.resolution_m == 0.1


# The same map written in the styles map_server (yaml-cpp) reads: what ROS 1
# and ROS 2 map_saver write, and what people write by hand.
MAP_STYLES = {
    "ros1 map_saver": SEED_YAML,
    "ros2 map_saver": (
        "image: map.pgm\nmode: trinary\nresolution: 0.05\n"
        "origin: [-51.224998, -51.224998, 0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n\n"
    ),
    "block origin": (
        "image: map.pgm\nresolution: 0.05\norigin:\n  - -51.224998\n"
        "  - -51.224998\n  - 0.0\nnegate: 0\noccupied_thresh: 0.65\n"
        "free_thresh: 0.196\n"
    ),
    "indented block origin": (
        "image: map.pgm\nresolution: 0.05\norigin:\n- -51.224998\n- -51.224998\n"
        "- 0.0\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    ),
    "flow mapping": (
        "{image: map.pgm, resolution: 0.05, origin: [-51.224998, -51.224998, 0.0],"
        " negate: 0, occupied_thresh: 0.65, free_thresh: 0.196}\n"
    ),
    "flow origin over lines": SEED_YAML.replace(
        "[-51.224998, -51.224998, 0.000000]", "[\n  -51.224998,\n  -51.224998,\n  0]"
    ),
    "quotes, comments, markers": (
        "%YAML 1.1\n---\n# saved by hand\nimage: 'map.pgm'  # the image\n"
        'resolution: "0.05"\norigin: [-51.224998, -51.224998, 0.0]\n'
        "negate: false\noccupied_thresh: 0.65\nfree_thresh: 0.196\n...\n"
    ),
    "exponents": SEED_YAML.replace("0.050000", "5e-2").replace("0.196", "1.96E-1"),
    "windows line ends and a BOM": "\ufeff" + SEED_YAML.replace("\n", "\r\n"),
    "anchors": SEED_YAML.replace(
        "origin: [-51.224998, -51.224998, 0.000000]",
        "origin: [&edge -51.224998, *edge, 0.0]",
    ),
}


@pytest.mark.parametrize("style", MAP_STYLES)
def test_every_yaml_style_map_server_reads_loads_the_same_map(tmp_path, style):
    path = _write(tmp_path, MAP_STYLES[style], _pgm([[0, 254], [205, 255]]))
    grid = load_map(path)
    assert grid.resolution_m == pytest.approx(0.05)
    assert grid.origin == MapOrigin(x=-51.224998, y=-51.224998, yaw=0.0)
    np.testing.assert_array_equal(grid.cells, [[-1, 0], [100, 0]])


@pytest.mark.parametrize(
    ("yaml_text", "field", "says"),
    [
        (SEED_YAML + "resolution: 0.1\n", "resolution", "duplicate key on line 7"),
        ("- image: map.pgm\n", "yaml", "expected 'key: value' pairs, got a list"),
        ("image: map.pgm\n---\nresolution: 0.05\n", "line 1", "single document"),
        ("image: [map.pgm\n", "line 1", "not valid YAML"),
        ("image: map.pgm\n\tresolution: 0.05\n", "line 2", "not valid YAML"),
        (
            SEED_YAML.replace("[-51.224998, -51.224998, 0.000000]", "{x: 1}"),
            "origin",
            "expected [x, y, yaw]",
        ),
        (SEED_YAML.replace("0.050000", "[0.05]"), "resolution", "expected a number"),
        (SEED_YAML.replace("0.050000", ".nan"), "resolution", "expected 0.001"),
        (SEED_YAML.replace("0.000000]", "yes]"), "origin", "expected [x, y, yaw]"),
    ],
)
def test_a_file_that_is_no_map_yaml_is_refused_by_field(
    tmp_path, yaml_text, field, says
):
    path = _write(tmp_path, yaml_text, _pgm([[0]]))
    with pytest.raises(MapFileError) as err:
        load_map(path)
    assert err.value.field == field, err.value
    assert says in str(err.value) and str(path) in str(err.value)


def test_a_yaml_of_more_than_a_megabyte_is_refused_unread(tmp_path):
    path = _write(tmp_path, SEED_YAML + "#" * (1 << 20), _pgm([[0]]))
    with pytest.raises(MapFileError, match="yaml: expected at most 1048576 bytes"):
        load_map(path)
