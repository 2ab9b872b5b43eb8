"""The phone formats (Sensor Server JSON, HyperIMU CSV, phyphox /get JSON):
any bytes raise only ``MessageError``; what parses is finite, and every
rotation is a unit quaternion."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from services.imu_bridge.core.errors import MessageError
from services.imu_bridge.core.hyperimu import LineSplitter, parse_line
from services.imu_bridge.core.phyphox import (
    Buffers,
    PhyphoxReader,
    parse_control_reply,
)
from services.imu_bridge.core.samples import RotationSample, SensorKind
from services.imu_bridge.core.sensorserver import parse_message
from tests.fuzz.conftest import FUZZ, RNGS, TIMEOUT_S, chunks, generate, mutated

pytestmark = pytest.mark.timeout(TIMEOUT_S)

NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.text(max_size=3),
    st.booleans(),
    st.none(),
)

SENSORSERVER = [
    b'{"values":[0.1,9.8,0.2],"timestamp":123456789,"accuracy":3,'
    b'"type":"android.sensor.accelerometer"}',
    b'{"values":[0.1,0.2,0.3,0.9,0.0],"timestamp":5,"accuracy":3,'
    b'"type":"android.sensor.rotation_vector"}',
]
HYPERIMU = [
    b"1700000000123,0.1,9.8,0.2,0.01,0.02,0.03,0.1,0.2,0.3\r\n",
    b"0.1,9.8,0.2,0.01,0.02,0.03,0.1,0.2,0.3#",
]
ORDER = ["accelerometer", "gyroscope", "rotation_vector"]
PHYPHOX = [
    json.dumps(
        {
            "buffer": {
                n: {"buffer": [0.1, 0.2], "size": 0, "updateMode": "partial"}
                for n in ("accX", "accY", "accZ", "acc_time")
            },
            "status": {"measuring": True},
        }
    ).encode()
]


def _check(samples) -> None:
    for s in samples:
        if isinstance(s, RotationSample):
            assert np.isfinite(s.quat_xyzw).all()
            assert abs(np.linalg.norm(s.quat_xyzw) - 1.0) < 1e-9
        else:
            assert np.isfinite(s.xyz).all()


@FUZZ
@given(data=mutated(SENSORSERVER), values=st.lists(NUMBERS, max_size=6))
def test_sensor_server_messages_raise_only_message_errors(data, values):
    for text in (
        data,
        json.dumps(
            {"values": values, "timestamp": 1, "type": "android.sensor.rotation_vector"}
        ),
    ):
        try:
            sample = parse_message(text, receive_ns=0)
        except MessageError:
            continue
        _check([sample])


@FUZZ
@given(rng=RNGS)
def test_hyperimu_streams_raise_only_message_errors(rng):
    data = generate(HYPERIMU, rng)
    splitter = LineSplitter(max_line_bytes=256)
    for chunk in chunks(data, rng):
        for line in splitter.feed(chunk):
            try:
                _check(parse_line(line, ORDER, receive_ns=0))
            except MessageError:
                pass


@FUZZ
@given(data=mutated(PHYPHOX), column=st.lists(NUMBERS, max_size=4))
def test_phyphox_replies_raise_only_message_errors(data, column):
    names = Buffers(x="accX", y="accY", z="accZ", time="acc_time")
    reader = PhyphoxReader({SensorKind.ACCELEROMETER: names})
    reader.query()
    generated = json.dumps(
        {
            "buffer": {
                n: {"buffer": column} for n in ("accX", "accY", "accZ", "acc_time")
            }
        }
    )
    for body in (data, generated):
        try:
            _check(reader.parse(body, receive_ns=0))
        except MessageError:
            pass
        reader.query()
    try:
        parse_control_reply(data)
    except MessageError:
        pass
