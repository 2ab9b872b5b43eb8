"""The three lidar formats: any byte stream, in any chunks, never raises.

Each decoder resyncs and counts; what it does return becomes sample blocks
and scans (the node's path) without error, with finite angles and ranges
that are finite or inf (no return).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given

from services.lidar.core import delta2a, ld06, rplidar
from services.lidar.core.assembler import Assembler, AssemblerParams
from services.lidar.core.models import MODELS
from tests.fuzz.conftest import FUZZ, RNGS, TIMEOUT_S, chunks, generate

pytestmark = pytest.mark.timeout(TIMEOUT_S)

N = 12
ANGLES = np.linspace(0.0, math.radians(30.0), N)
RANGES = np.linspace(0.2, 8.0, N)

SEEDS = {
    "ld06": [
        ld06.encode_packet(
            speed_rev_s=10.0,
            start_angle_rad=0.0,
            end_angle_rad=math.radians(30.0),
            ranges_m=RANGES,
            intensities=np.full(N, 200),
        )
        * 2
    ],
    "delta2a": [
        delta2a.encode_measurement(
            speed_rev_s=5.0,
            start_angle_rad=0.0,
            ranges_m=RANGES,
            qualities=np.full(N, 40),
            checksum=checksum,
        )
        for checksum in ("sum", "crc16")
    ],
    "rplidar": [
        bytes.fromhex("a55a0500004081")
        + rplidar.encode_nodes(ANGLES, RANGES, np.full(N, 40), ANGLES == 0.0),
        bytes.fromhex("a55a1400000004") + bytes(20),
        bytes.fromhex("a55a0300000006") + bytes(3),
    ],
}


def _check_blocks(name: str, frames: list) -> None:
    model = MODELS[name]
    assembler = Assembler(AssemblerParams(range_min_m=0.05, range_max_m=12.0))
    for block in model.to_blocks(frames):
        assert np.isfinite(block.angles_rad).all()
        assert not np.isnan(block.ranges_m).any()
        for scan in assembler.push(block):
            assert not np.isnan(scan.ranges_m).any()


@pytest.mark.parametrize("name", sorted(SEEDS))
@FUZZ
@given(rng=RNGS)
def test_every_lidar_decoder_takes_any_stream(name, rng):
    raw = generate(SEEDS[name], rng)
    decoder = MODELS[name].make_decoder(0.0)
    frames = []
    for i, chunk in enumerate(chunks(raw, rng)):
        frames += decoder.feed(chunk, stamp_ns=i * 1_000_000)
    assert decoder.stats.bytes_in == len(raw)
    _check_blocks(name, frames)
