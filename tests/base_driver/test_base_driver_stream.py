"""Stream decoding survives garbage and counts every failure (never raises)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from schemas import Quaternion, Vector3
from services.base_driver.core.protocol import (
    Telemetry,
    WheelCommand,
    encode_frame,
)
from services.base_driver.core.stream import StreamDecoder


def _telemetry(seq: int) -> Telemetry:
    return Telemetry(
        seq=seq,
        micros=seq * 20_000,
        counts=(seq, -seq, 2 * seq, 0),
        speed_mps=(0.5, 0.5, 0.5, 0.5),
        target_mps=(0.5, 0.5, 0.5, 0.5),
        pwm=(100, 100, 100, 100),
        orientation=Quaternion(),
        gyro_rad_s=Vector3(),
        accel_mps2=Vector3(z=9.8125),  # exact in float32
        control_period_us=10_000,
        busy_us_max=100,
        flags=0,
        cmd_seq=1,
        rx_bad=0,
        tx_dropped=0,
        dmp_status=0,
    )


def test_back_to_back_frames_in_one_chunk_all_decode() -> None:
    data = b"".join(encode_frame(_telemetry(i)) for i in range(10))
    dec = StreamDecoder()
    msgs = dec.feed(data)
    assert [m.seq for m in msgs] == list(range(10))
    assert dec.stats().frames_ok == 10
    assert dec.stats().bad_bytes == 0


def test_frames_split_at_every_byte_boundary_decode() -> None:
    frame = encode_frame(_telemetry(3))
    dec = StreamDecoder()
    out = []
    for i in range(len(frame)):
        out += dec.feed(frame[i : i + 1])
    assert len(out) == 1 and out[0] == _telemetry(3)


def test_garbage_is_counted_by_kind_and_the_stream_resynchronises() -> None:
    good = encode_frame(WheelCommand(cmd_seq=1, target_mps=(0.5, 0.5, 0.5, 0.5)))
    corrupt = bytearray(good)
    corrupt[5] ^= 0x40
    stream = (
        b"\x05\x11\x22\x00"  # COBS block past the end
        + b"\x00\x00"  # empty frames: ignored
        + bytes(corrupt)  # CRC failure
        + b"\x55" * 300  # oversized run ...
        + good  # ... whose frame ends at this good frame's delimiter: lost with it
        + good[:6]
        + b"\x00"  # truncated frame: its last COBS block runs past the end
        + good
    )
    dec = StreamDecoder()
    msgs = dec.feed(stream)
    s = dec.stats()
    assert len(msgs) == 1
    assert s.framing_errors == 2
    assert s.crc_errors == 1
    assert s.oversized == 1
    assert s.frames_ok == 1
    assert s.bytes_in == len(stream)


def test_sequence_gaps_count_lost_packets_and_restarts() -> None:
    dec = StreamDecoder()
    for seq in (0, 1, 2, 5, 6, 0, 1):
        dec.feed(encode_frame(_telemetry(seq)))
    s = dec.stats()
    assert s.seq_gaps == 1
    assert s.packets_lost == 2
    assert s.seq_resets == 1


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=600))
def test_random_bytes_never_raise_and_a_following_frame_still_decodes(
    junk: bytes,
) -> None:
    dec = StreamDecoder()
    dec.feed(junk)
    msgs = dec.feed(b"\x00" + encode_frame(_telemetry(7)))
    assert msgs[-1] == _telemetry(7)


def test_seeded_bit_flips_are_never_accepted_as_other_messages() -> None:
    """CRC-16 catches every 1-3 bit error in a packet this short."""
    rng = np.random.default_rng(0)
    frame = bytearray(encode_frame(_telemetry(9)))
    dec = StreamDecoder()
    for _ in range(300):
        bad = bytearray(frame)
        for pos in rng.choice(len(bad) - 1, size=rng.integers(1, 4), replace=False):
            bad[pos] ^= 1 << int(rng.integers(0, 8))
        for m in dec.feed(bytes(bad)):
            assert m == _telemetry(9)
