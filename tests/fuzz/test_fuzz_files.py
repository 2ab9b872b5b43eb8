"""Config, map, world and MCAP files: any bytes raise only the loader's own
error (``ConfigError``, ``MapFileError``, ``WorldFileError``,
``RecordingError``), never a crash or a hang.

Each example rewrites a file in a private directory and loads it, as a user
pointing mecanav at a broken file would.
"""

from __future__ import annotations

import io
import random
import tempfile
from pathlib import Path

import msgspec
import numpy as np
import pytest
from hypothesis import given
from mcap.writer import Writer

from mecanav.config import ConfigError, MecanavConfig, dump_config, load_config
from mecanav.mapfile import MapFileError, encode_pgm, load_map
from mecanav.tools.record import RAW_ENCODING, RecordingError, read_messages
from services.sim.worlds import WorldFileError, load_world
from tests.conftest import REPO
from tests.fuzz.conftest import FUZZ, RNGS, TIMEOUT_S, generate, mutated

pytestmark = pytest.mark.timeout(TIMEOUT_S)

WORK = Path(tempfile.mkdtemp(prefix="mecanav-fuzz-"))

# Literals that break types, ranges and TOML itself, put in place of a value.
TOML_VALUES = [
    "-1", "0", "1e999", "-1e999", "nan", "inf", "99999999999999999999999",
    '"x"', '""', "[]", "[1, 2]", "{}", "{a = 1}", "true", "1979-05-27",
    '"\\u0000"', "[[]]", "0x7fffffffffffffff", "-0.0", "1_0",
]  # fmt: skip


def replace_values(text: str, rng: random.Random) -> str:
    """``text`` with a few ``key = value`` lines given another value."""
    lines = text.splitlines()
    assignments = [i for i, line in enumerate(lines) if " = " in line]
    for _ in range(rng.randint(1, 3)):
        if not assignments:
            break
        i = rng.choice(assignments)
        key = lines[i].split(" = ", 1)[0]
        lines[i] = f"{key} = {rng.choice(TOML_VALUES)}"
    return "\n".join(lines) + "\n"


def toml_text(seeds: list[str], rng: random.Random) -> bytes:
    """Half the time bytes mutated, half a value replaced (still TOML)."""
    if rng.random() < 0.5:
        return generate([s.encode() for s in seeds], rng)
    return replace_values(rng.choice(seeds), rng).encode()


CONFIG_SEEDS = [
    dump_config(MecanavConfig()),
    (REPO / "config" / "sim.toml").read_text(),
    (REPO / "config" / "robot.toml").read_text(),
]


@FUZZ
@given(rng=RNGS)
def test_config_files_raise_only_config_errors(rng):
    path = WORK / "robot.toml"
    path.write_bytes(toml_text(CONFIG_SEEDS, rng))
    try:
        config = load_config(path)
    except ConfigError:
        return
    # What loads prints and loads again the same (compared as text: NaN != NaN).
    text = dump_config(config)
    assert dump_config(msgspec.toml.decode(text.encode(), type=MecanavConfig)) == text


GREY = np.array([[254, 0, 205], [0, 254, 254]], dtype=np.uint8)
MAP_YAML = (
    "image: {image}\nresolution: 0.05\norigin: [-0.5, -0.5, 0.0]\nnegate: 0\n"
    "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
)


def _png(grey: np.ndarray) -> bytes:
    from PIL import Image

    out = io.BytesIO()
    Image.fromarray(grey).save(out, format="PNG")
    return out.getvalue()


IMAGES = {
    "m.pgm": [encode_pgm(GREY), b"P2\n3 2\n255\n254 0 205\n0 254 254\n"],
    "m.png": [_png(GREY)],
}


@FUZZ
@given(rng=RNGS)
def test_map_files_raise_only_map_file_errors(rng):
    name = rng.choice(sorted(IMAGES))
    yaml = MAP_YAML.format(image=name).encode()
    (WORK / "map.yaml").write_bytes(
        yaml if rng.random() < 0.3 else generate([yaml], rng, 200)
    )
    (WORK / name).write_bytes(generate(IMAGES[name], rng, 200))
    try:
        grid = load_map(WORK / "map.yaml")
    except MapFileError:
        return
    assert grid.cells.ndim == 2 and grid.resolution_m > 0


WORLD_DIR = WORK / "world"
WORLD_DIR.mkdir()
(WORLD_DIR / "m.yaml").write_text(MAP_YAML.format(image="m.pgm"))
(WORLD_DIR / "m.pgm").write_bytes(encode_pgm(np.full((20, 20), 254, np.uint8)))
WORLD_SEEDS = [
    'map = "m.yaml"\n[start]\nx = 0.2\ny = 0.2\nyaw = 0.0\n'
    "[[boxes]]\nx = 0.5\ny = 0.5\nlength_m = 0.2\nwidth_m = 0.1\n"
    "[[circles]]\nx = 0.3\ny = 0.4\nradius_m = 0.1\n"
    "[[moving_boxes]]\nwaypoints = [[0.1, 0.1], [0.5, 0.5]]\nlength_m = 0.2\n"
    "width_m = 0.1\nspeed_m_s = 0.3\n",
]


@FUZZ
@given(rng=RNGS)
def test_world_files_raise_only_world_file_errors(rng):
    path = WORLD_DIR / "w.toml"
    path.write_bytes(toml_text(WORLD_SEEDS, rng))
    try:
        loaded = load_world(path)
    except WorldFileError:
        return
    assert loaded.world is not None


def _recording() -> bytes:
    from mecanav.runtime.codec import encode
    from schemas import LaserScan, TwistStamped

    out = io.BytesIO()
    writer = Writer(out)
    writer.start()
    channel = writer.register_channel(
        topic="robot/cmd_vel", message_encoding=RAW_ENCODING, schema_id=0
    )
    for i, message in enumerate([TwistStamped(), LaserScan(), TwistStamped()]):
        writer.add_message(channel, i, encode(message), i)
    writer.finish()
    return out.getvalue()


MCAP_SEEDS = [_recording()]


@FUZZ
@given(data=mutated(MCAP_SEEDS))
def test_mcap_files_raise_only_recording_errors(data):
    path = WORK / "run.mcap"
    path.write_bytes(data)
    try:
        messages = list(read_messages(path))
    except RecordingError:
        return
    assert len(messages) <= 3


def test_an_integer_of_thousands_of_digits_is_a_config_and_world_error():
    """Found by the fuzz run: tomllib raises a bare ValueError for integers
    beyond Python's 4300-digit conversion limit."""
    huge = "9" * 5000
    path = WORK / "huge.toml"
    path.write_text(f"name = {huge}\n")
    with pytest.raises(ConfigError, match="4300"):
        load_config(path)
    path.write_text(f'map = "m.yaml"\n[start]\nx = {huge}\ny = 0.0\n')
    with pytest.raises(WorldFileError, match="4300"):
        load_world(path)


def test_a_png_with_a_truncated_header_chunk_is_a_map_file_error():
    """Found by the fuzz run: Pillow raises a bare ValueError, not an
    OSError, when the IHDR chunk is shorter than its 13 bytes."""
    png = bytearray(_png(GREY))
    png[8:12] = (5).to_bytes(4, "big")  # IHDR's length field
    (WORK / "short.png").write_bytes(png)
    (WORK / "short.yaml").write_text(MAP_YAML.format(image="short.png"))
    with pytest.raises(MapFileError, match="cannot read PNG"):
        load_map(WORK / "short.yaml")


def test_a_chunk_naming_an_impossible_size_is_a_recording_error():
    """Found by the fuzz run: a zstd frame header whose content-size field
    names exabytes makes the decompressor raise MemoryError."""
    data = bytearray(_recording())
    frame = data.find(b"\x28\xb5\x2f\xfd")  # the chunk's zstd frame magic
    data[frame + 4] = 0xD3  # frame header: an 8-byte content size follows
    (WORK / "huge.mcap").write_bytes(data)
    with pytest.raises(RecordingError, match="MemoryError"):
        list(read_messages(WORK / "huge.mcap"))
