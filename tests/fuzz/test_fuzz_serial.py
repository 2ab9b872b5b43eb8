"""The Due's serial protocol: any byte stream, in any chunks, never raises.

``StreamDecoder.feed`` counts failures instead of raising; ``decode_packet``
and ``cobs_decode`` raise only the core's ``ProtocolError`` family.
"""

from __future__ import annotations

import pytest
from hypothesis import given

from schemas import Quaternion, Vector3
from services.base_driver.core.errors import ProtocolError
from services.base_driver.core.framing import cobs_decode, cobs_encode
from services.base_driver.core.protocol import (
    Hello,
    Telemetry,
    decode_packet,
    encode_frame,
    encode_packet,
)
from services.base_driver.core.stream import StreamDecoder
from tests.fuzz.conftest import FUZZ, RNGS, TIMEOUT_S, chunks, generate

pytestmark = pytest.mark.timeout(TIMEOUT_S)

TELEMETRY = Telemetry(
    seq=7,
    micros=140_000,
    counts=(7, -7, 14, 0),
    speed_mps=(0.5, 0.5, 0.5, 0.5),
    target_mps=(0.5, 0.5, 0.5, 0.5),
    pwm=(100, 100, 100, 100),
    orientation=Quaternion(),
    gyro_rad_s=Vector3(),
    accel_mps2=Vector3(z=9.8125),
    control_period_us=10_000,
    busy_us_max=100,
    flags=0,
    cmd_seq=1,
    rx_bad=0,
    tx_dropped=0,
    dmp_status=0,
)
FRAMES = [encode_frame(TELEMETRY), encode_frame(Hello(nonce=42))]
STREAMS = [FRAMES[0] * 3, FRAMES[1] + FRAMES[0], b"\x00" + FRAMES[0]]
PACKETS = [encode_packet(TELEMETRY), encode_packet(Hello(nonce=42))]


@FUZZ
@given(rng=RNGS)
def test_the_stream_decoder_counts_whatever_comes_and_never_raises(rng):
    data = generate(STREAMS, rng)
    decoder = StreamDecoder()
    messages = [m for chunk in chunks(data, rng) for m in decoder.feed(chunk)]
    stats = decoder.stats()
    assert stats.bytes_in == len(data)
    assert stats.frames_ok == len(messages)
    # Same stream, one chunk: the same messages (chunking never matters).
    assert StreamDecoder().feed(data) == messages


@FUZZ
@given(rng=RNGS)
def test_packets_and_frames_raise_only_protocol_errors(rng):
    packet = generate(PACKETS, rng, max_noise=128)
    frame = generate([p.replace(b"\x00", b"\x01") for p in PACKETS], rng, 300)
    try:
        message = decode_packet(packet)
    except ProtocolError:
        pass
    else:
        assert decode_packet(encode_packet(message)) == message
    try:
        decoded = cobs_decode(frame)
    except ProtocolError:
        pass
    else:
        assert b"\x00" not in cobs_encode(decoded)
