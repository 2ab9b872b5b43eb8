"""Sensor Server, HyperIMU and phyphox parsers on the formats of ``docs/devices.md``."""

from __future__ import annotations

import json
import math
from urllib.parse import unquote

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.imu_bridge.core import (
    MessageError,
    RotationSample,
    SensorKind,
    UnknownSensorError,
    VectorSample,
)
from services.imu_bridge.core.hyperimu import LineSplitter, parse_line
from services.imu_bridge.core.phyphox import Buffers, PhyphoxReader, parse_control_reply
from services.imu_bridge.core.sensorserver import connect_path, parse_message

ACC, GYR, ROT = (
    SensorKind.ACCELEROMETER,
    SensorKind.GYROSCOPE,
    SensorKind.ROTATION_VECTOR,
)


# Sensor Server ------------------------------------------------------------------


def test_single_sensor_message_takes_its_type_from_the_endpoint() -> None:
    text = '{"values":[0.1,9.7,0.3],"timestamp":123456789,"accuracy":3}'
    sample = parse_message(text, 42, "android.sensor.accelerometer")
    assert isinstance(sample, VectorSample)
    assert sample.kind is ACC
    assert (sample.phone_ns, sample.receive_ns) == (123456789, 42)
    np.testing.assert_array_equal(sample.xyz, [0.1, 9.7, 0.3])


def test_multi_sensor_message_names_its_type() -> None:
    text = json.dumps(
        {
            "type": "android.sensor.gyroscope",
            "values": [0.0, 0.0, 0.5],
            "timestamp": 7,
            "accuracy": 3,
        }
    )
    assert parse_message(text, 0).kind is GYR


def test_rotation_vector_becomes_the_unit_quaternion_xyzw() -> None:
    """90° about z: [0, 0, sin 45°, cos 45°, accuracy] (already x, y, z, w)."""
    s = math.sin(math.pi / 4)
    text = json.dumps(
        {
            "type": "android.sensor.rotation_vector",
            "values": [0.0, 0.0, s, s, 0.1],
            "timestamp": 1,
        }
    )
    sample = parse_message(text, 0)
    assert isinstance(sample, RotationSample)
    np.testing.assert_allclose(sample.quat_xyzw, [0.0, 0.0, s, s])


def test_three_value_rotation_vector_recovers_the_scalar_part() -> None:
    text = '{"values":[0.0,0.6,0.0],"timestamp":1}'
    sample = parse_message(text, 0, "android.sensor.rotation_vector")
    np.testing.assert_allclose(sample.quat_xyzw, [0.0, 0.6, 0.0, 0.8])


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("not json", "expected JSON"),
        ("[1, 2]", "JSON object"),
        ('{"values":[1,2],"timestamp":1}', "at least 3 finite"),
        ('{"values":[1,2,3],"timestamp":"x"}', "integer 'timestamp'"),
    ],
)
def test_malformed_messages_say_what_was_expected(text: str, match: str) -> None:
    with pytest.raises(MessageError, match=match):
        parse_message(text, 0, "android.sensor.accelerometer")


def test_unused_sensor_is_reported_as_unknown() -> None:
    text = '{"type":"android.sensor.light","values":[1,2,3],"timestamp":1}'
    with pytest.raises(UnknownSensorError, match="android.sensor.light"):
        parse_message(text, 0)


def test_connect_paths_for_one_and_several_sensors() -> None:
    assert connect_path([ACC]) == "/sensor/connect?type=android.sensor.accelerometer"
    path = connect_path([ACC, GYR])
    assert path.startswith("/sensors/connect?types=")
    assert json.loads(unquote(path.split("=", 1)[1])) == [
        "android.sensor.accelerometer",
        "android.sensor.gyroscope",
    ]


# HyperIMU -----------------------------------------------------------------------

ORDER = ("accelerometer", "gyroscope", "rotation_vector")


def test_line_with_leading_unix_ms_stamp() -> None:
    line = "1700000000123,0.1,0.2,9.8,0.0,0.0,0.5,0.0,0.0,0.0"
    acc, gyr, rot = parse_line(line, ORDER, receive_ns=5)
    assert acc.phone_ns == 1_700_000_000_123_000_000
    np.testing.assert_array_equal(acc.xyz, [0.1, 0.2, 9.8])
    np.testing.assert_array_equal(gyr.xyz, [0.0, 0.0, 0.5])
    np.testing.assert_array_equal(rot.quat_xyzw, [0.0, 0.0, 0.0, 1.0])


def test_line_without_stamp_uses_the_receive_time() -> None:
    (gyr,) = parse_line("0.0,0.0,0.5,1,2,3", ("gyroscope", "magnetometer"), 99)
    assert gyr.kind is GYR and gyr.phone_ns == 99


@pytest.mark.parametrize(
    ("line", "match"),
    [("1,2,3", "expected 9 values"), ("a,b,c,d,e,f,g,h,i", "expected numbers")],
)
def test_bad_lines_say_what_was_expected(line: str, match: str) -> None:
    with pytest.raises(MessageError, match=match):
        parse_line(line, ORDER, 0)


def test_splitter_cuts_at_crlf_and_hash() -> None:
    splitter = LineSplitter()
    assert splitter.feed(b"1,2,3\r\n4,5,6#7,8") == ["1,2,3", "4,5,6"]
    assert splitter.feed(b",9#") == ["7,8,9"]


def test_splitter_drops_an_endless_run_without_separators() -> None:
    splitter = LineSplitter(max_line_bytes=16)
    assert splitter.feed(b"x" * 40) == []
    assert splitter.dropped_bytes == 40
    assert splitter.feed(b"1,2,3\n") == ["1,2,3"]


@settings(max_examples=100, deadline=None)
@given(
    lines=st.lists(
        st.lists(st.floats(-50, 50, allow_nan=False), min_size=3, max_size=3),
        min_size=1,
        max_size=10,
    ),
    seps=st.lists(st.sampled_from([b"\r\n", b"#", b"\n"]), min_size=10, max_size=10),
    garbage=st.binary(max_size=30).filter(lambda b: not set(b) & set(b"\r\n#")),
    cuts=st.lists(st.integers(0, 1000), max_size=20),
)
def test_any_chunking_and_leading_garbage_keep_every_line(
    lines, seps, garbage: bytes, cuts: list[int]
) -> None:
    texts = [",".join(repr(v) for v in values) for values in lines]
    stream = (
        garbage
        + b"\n"
        + b"".join(t.encode() + sep for t, sep in zip(texts, seps, strict=False))
    )
    points = sorted({c % (len(stream) + 1) for c in cuts})
    edges = [0, *points, len(stream)]
    splitter = LineSplitter()
    got = [
        ln
        for a, b in zip(edges, edges[1:], strict=False)
        for ln in splitter.feed(stream[a:b])
    ]
    parsed = []
    for line in got:
        try:
            parsed.append(parse_line(line, ("gyroscope",), 0)[0].xyz.tolist())
        except MessageError:
            continue
    assert parsed[-len(lines) :] == lines


# phyphox ------------------------------------------------------------------------

ACC_BUFFERS = {ACC: Buffers(x="accX", y="accY", z="accZ", time="acc_time")}


def _reply(t: list, x: list) -> bytes:
    return json.dumps(
        {
            "buffer": {
                "accX": {"size": 0, "updateMode": "partial", "buffer": x},
                "accY": {"size": 0, "updateMode": "partial", "buffer": [0.0] * len(x)},
                "accZ": {"size": 0, "updateMode": "partial", "buffer": [9.8] * len(x)},
                "acc_time": {"size": 0, "updateMode": "partial", "buffer": t},
            },
            "status": {"measuring": True},
        }
    ).encode()


def test_first_query_asks_for_the_latest_values_then_only_newer_ones() -> None:
    reader = PhyphoxReader(ACC_BUFFERS)
    assert reader.query() == "/get?accX&accY&accZ&acc_time"
    samples = reader.parse(_reply([1.5], [0.25]), receive_ns=3)
    assert [s.phone_ns for s in samples] == [1_500_000_000]
    assert reader.query() == (
        "/get?accX=1.5|acc_time&accY=1.5|acc_time&accZ=1.5|acc_time&acc_time=1.5"
    )


def test_values_already_seen_and_nulls_are_skipped() -> None:
    reader = PhyphoxReader(ACC_BUFFERS)
    reader.parse(_reply([1.0], [0.0]), 0)
    samples = reader.parse(_reply([1.0, 1.01, None, 1.03], [0.0, 0.1, 0.2, 0.3]), 0)
    assert [s.phone_ns for s in samples] == [1_010_000_000, 1_030_000_000]
    np.testing.assert_allclose(samples[1].xyz, [0.3, 0.0, 9.8])


def test_reply_without_a_buffer_names_what_came() -> None:
    with pytest.raises(MessageError, match="expected buffer 'accX'"):
        PhyphoxReader(ACC_BUFFERS).parse(b'{"buffer": {}}', 0)


def test_control_reply_is_read_although_it_is_not_json() -> None:
    assert parse_control_reply(b'{"result" = true}') is True
    assert parse_control_reply(b'{"result": false}') is False
    with pytest.raises(MessageError, match="result"):
        parse_control_reply(b"<html>")
