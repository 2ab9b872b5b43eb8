"""Baud detection, the config's defaults and checks, and the core's purity."""

from __future__ import annotations

import msgspec
import numpy as np
import pytest

from services.lidar.build import assembler_params
from services.lidar.config import LidarConfig
from services.lidar.core import BaudNotFoundError, Delta2aDecoder, delta2a, detect_baud

SPEED_FRAME = bytes.fromhex("AA 00 09 00 61 AE 00 01 69 02 2C")


def make_decoder(baud: int) -> Delta2aDecoder:
    return Delta2aDecoder(byte_period_ns=1e10 / baud)


def port_at(true_baud: int, reads: list[int]):
    """A port whose right baud yields frames and whose wrong one yields noise."""
    noise = bytes(np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8))
    noise = noise.replace(b"\xaa", b"\x55")

    def read(baud: int):
        reads.append(baud)
        data = SPEED_FRAME * 20 if baud == true_baud else noise
        for i in range(0, len(data), 64):
            yield data[i : i + 64]

    return read


def test_detection_falls_back_to_115200_when_230400_gives_no_frame() -> None:
    reads: list[int] = []
    lock = detect_baud(
        (230400, 115200), port_at(115200, reads), make_decoder, budget_bytes=2048
    )
    assert lock.baud == 115200
    assert reads == [230400, 115200]
    assert lock.frames[0].speed_rev_s == pytest.approx(5.25)


def test_detection_locks_on_the_first_candidate_without_trying_others() -> None:
    reads: list[int] = []
    lock = detect_baud(
        (230400, 115200), port_at(230400, reads), make_decoder, budget_bytes=2048
    )
    assert (lock.baud, reads) == (230400, [230400])
    more = lock.decoder.feed(SPEED_FRAME)
    assert len(more) == 1


def test_detection_without_frames_names_every_baud_tried() -> None:
    with pytest.raises(BaudNotFoundError, match=r"230400 \(2048 bytes\), 115200"):
        detect_baud(
            (230400, 115200), port_at(9600, []), make_decoder, budget_bytes=2048
        )


def test_default_config_is_the_seed_delta2a() -> None:
    cfg = LidarConfig()
    assert (cfg.model, cfg.baud_candidates, cfg.bins) == (
        "delta2a",
        (230400, 115200),
        "native",
    )
    assert cfg.frame_id == "laser"
    params = assembler_params(cfg)
    assert (params.range_min_m, params.range_max_m, params.bins) == (0.13, 8.0, None)


def test_config_overrides_reach_the_assembler() -> None:
    cfg = msgspec.convert(
        {
            "model": "ld06",
            "bins": 720,
            "range_max_m": 6.0,
            "crop": [{"start_rad": 3.0, "end_rad": 3.3}],
        },
        LidarConfig,
    )
    params = assembler_params(cfg)
    assert (params.range_min_m, params.range_max_m, params.bins) == (0.02, 6.0, 720)
    assert params.crop[0].end_rad == 3.3


@pytest.mark.parametrize(
    ("field", "value", "path"),
    [("bins", 0, "$.bins"), ("model", "hokuyo", "$.model"), ("baud", 1, "baud")],
)
def test_config_rejects_bad_values_naming_the_path(field, value, path) -> None:
    with pytest.raises(msgspec.ValidationError, match=path.replace("$", r"\$")):
        msgspec.convert({field: value}, LidarConfig)


def test_config_reads_from_toml() -> None:
    text = b"""
model = "rplidar"
port = "/dev/ttyACM0"
baud_candidates = [115200]
min_range_m = 0.2

[[crop]]
start_rad = 1.0
end_rad = 1.5
"""
    cfg = msgspec.toml.decode(text, type=LidarConfig)
    assert cfg.baud_candidates == (115200,)
    assert cfg.crop[0].start_rad == 1.0
    assert assembler_params(cfg).range_min_m == 0.15


def test_bench_stream_decodes_to_whole_turns() -> None:
    from harness.lidar import bench

    stream = bench.delta2a_stream(2, np.random.default_rng(0))
    frames = delta2a.Delta2aDecoder().feed(stream)
    assert len(frames) == 32
    assert frames[16].start_angle_rad == 0.0
