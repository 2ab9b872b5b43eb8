"""AMCL's map from a map_server file (``[amcl] map_path``): loaded, shared, refused.

The file semantics (negate, thresholds, trinary) are ROS map_server's
(``image_loader.cpp``), implemented once in :mod:`mecanav.mapfile`.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from pathlib import Path

import msgspec
import numpy as np
import pytest

from mecanav.config import MecanavConfig
from mecanav.mapfile import encode_pgm, load_map
from mecanav.runtime import Node, ServiceUnavailable
from schemas import GlobalLocalizationRequest
from services.amcl import node as amcl_node
from services.amcl.config import AmclConfig
from services.sim.worlds import HERE
from tests.conftest import loopback

LAB_YAML = HERE / "lab.yaml"


def _global_localization(probe: Node, timeout_s: float = 10.0):
    """Call ``global_localization`` once the node serves it (after it starts)."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return probe.call(
                probe.keys.global_localization, GlobalLocalizationRequest()
            )
        except ServiceUnavailable:
            if time.monotonic() > deadline:
                raise
            probe.wait(0.1)


def _config(**amcl) -> MecanavConfig:
    return MecanavConfig(amcl=AmclConfig(**amcl))


@pytest.fixture
def start_amcl(port):
    """Start the AMCL node with a config; yield a probe node on the same network."""
    started = []

    def start(config: MecanavConfig) -> Node:
        probe = Node("probe", loopback(listen_port=port)).__enter__()
        amcl = Node("amcl", loopback(connect_port=port)).__enter__()
        thread = threading.Thread(
            target=amcl_node.run, args=(config, amcl), daemon=True
        )
        started.append((probe, amcl, thread))
        return probe, thread

    yield start
    for probe, amcl, thread in started:
        amcl.stop()
        thread.join(timeout=5)
        amcl.__exit__(None, None, None)
        probe.__exit__(None, None, None)


def test_node_loads_the_map_file_and_republishes_it_on_the_latched_map_key(
    start_amcl,
):
    probe, thread = start_amcl(_config(map_path=str(LAB_YAML)))
    maps: queue.Queue = queue.Queue()
    probe.subscribe(probe.keys.map, maps.put)
    thread.start()
    grid = maps.get(timeout=10.0)
    expected = load_map(LAB_YAML)
    np.testing.assert_array_equal(grid.cells_array, expected.cells)
    assert grid.resolution_m == expected.resolution_m
    assert (grid.origin.x, grid.origin.y) == (expected.origin.x, expected.origin.y)
    assert grid.frame_id == "map"
    reply = _global_localization(probe)
    assert reply.particles == AmclConfig().filter.global_particles


def test_node_keeps_the_file_map_to_itself_when_told_not_to_publish(start_amcl):
    probe, thread = start_amcl(_config(map_path=str(LAB_YAML), publish_map=False))
    maps: queue.Queue = queue.Queue()
    probe.subscribe(probe.keys.map, maps.put)
    thread.start()
    # The filter is on the file's map (the call needs one) ...
    assert _global_localization(probe).ok
    # ... and nothing went out on the map key (latched: it would be here by now).
    with pytest.raises(queue.Empty):
        maps.get(timeout=1.0)


def test_a_negated_map_file_marks_its_white_pixels_occupied(tmp_path, start_amcl):
    """negate: 1 reads a pixel v as p = v / 255 (map_server): a white border
    (255) is occupied, black (0) free, mid grey (128, p = 0.50) unknown."""
    pixels = np.zeros((20, 30), np.uint8)
    pixels[0, :] = pixels[-1, :] = pixels[:, 0] = pixels[:, -1] = 255
    pixels[5:8, 5:8] = 128
    (tmp_path / "room.pgm").write_bytes(encode_pgm(pixels))
    (tmp_path / "room.yaml").write_text(
        "image: room.pgm\nresolution: 0.1\norigin: [-1.0, -1.0, 0.0]\n"
        "negate: 1\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    probe, thread = start_amcl(_config(map_path=str(tmp_path / "room.yaml")))
    maps: queue.Queue = queue.Queue()
    probe.subscribe(probe.keys.map, maps.put)
    thread.start()
    cells = maps.get(timeout=10.0).cells_array
    assert cells.shape == (20, 30)
    assert (cells[0, :] == 100).all() and (cells[:, 0] == 100).all()
    assert cells[10, 15] == 0
    # Image row 0 is the top; grid row 0 the bottom.
    assert (cells[12:15, 5:8] == -1).all()


def _broken_yaml(tmp_path: Path) -> Path:
    path = tmp_path / "broken.yaml"
    path.write_text(
        f"image: {HERE / 'lab.pgm'}\norigin: [0, 0, 0]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    return path


def test_a_broken_map_file_stops_the_node_naming_file_and_field(tmp_path, port, caplog):
    path = _broken_yaml(tmp_path)
    with (
        Node("amcl", loopback(listen_port=port)) as amcl,
        caplog.at_level(logging.ERROR),
        pytest.raises(SystemExit) as exc,
    ):
        amcl_node.run(_config(map_path=str(path)), amcl)
    assert exc.value.code == 2
    assert f"{path}: resolution: missing key" in caplog.text


@pytest.mark.timeout(60)
def test_mecanav_run_amcl_with_a_missing_map_file_exits_2_with_the_path(
    tmp_path, spawn
):
    missing = tmp_path / "nowhere.yaml"
    config = tmp_path / "robot.toml"
    config.write_bytes(msgspec.toml.encode({"amcl": {"map_path": str(missing)}}))
    child = spawn(
        "-m", "mecanav", "run", "amcl", "--config", str(config), "--no-multicast"
    )
    _, err = child.communicate(timeout=50)
    assert child.returncode == 2, err
    assert f"{missing}: yaml: file not found" in err
