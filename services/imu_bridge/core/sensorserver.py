"""Sensor Server (Android): WebSocket URLs and JSON messages → typed samples."""

from __future__ import annotations

import json
from collections.abc import Sequence
from urllib.parse import quote

import numpy as np

from .errors import MessageError, UnknownSensorError
from .samples import (
    PhoneSample,
    RotationSample,
    SensorKind,
    VectorSample,
    finite_number,
    rotation_vector_quaternion,
)

ANDROID_TYPES: dict[str, SensorKind] = {
    "android.sensor.accelerometer": SensorKind.ACCELEROMETER,
    "android.sensor.gyroscope": SensorKind.GYROSCOPE,
    "android.sensor.rotation_vector": SensorKind.ROTATION_VECTOR,
}
ANDROID_NAMES = {kind: name for name, kind in ANDROID_TYPES.items()}


def connect_path(kinds: Sequence[SensorKind]) -> str:
    """The endpoint path: ``/sensor/connect?type=..`` for one, ``/sensors/..`` else."""
    names = [ANDROID_NAMES[k] for k in kinds]
    if len(names) == 1:
        return f"/sensor/connect?type={names[0]}"
    return "/sensors/connect?types=" + quote(json.dumps(names, separators=(",", ":")))


def parse_message(
    text: str | bytes, receive_ns: int, sensor_type: str | None = None
) -> PhoneSample:
    """One message ``{"values": [...], "timestamp": ns, "accuracy": n(, "type": ..)}``.

    ``sensor_type`` is the Android type of a single-sensor endpoint (its
    messages carry no ``"type"``). Units are Android's and already SI.
    """
    try:
        message = json.loads(text)
    except (ValueError, UnicodeDecodeError) as exc:
        raise MessageError(
            f"Sensor Server message: expected JSON, got {_show(text)} ({exc})"
        ) from None
    if not isinstance(message, dict):
        raise MessageError(
            f"Sensor Server message: expected a JSON object, got {_show(text)}"
        )
    name = message.get("type", sensor_type)
    kind = ANDROID_TYPES.get(name) if isinstance(name, str) else None
    if kind is None:
        raise UnknownSensorError(
            f"Sensor Server message: expected a type in {sorted(ANDROID_TYPES)}, "
            f"got {name!r}"
        )
    values = message.get("values")
    stamp = message.get("timestamp")
    if (
        not isinstance(values, list)
        or len(values) < 3
        or not all(finite_number(v) for v in values)
    ):
        raise MessageError(
            f"Sensor Server {name}: expected 'values' with at least 3 finite numbers, "
            f"got {values!r}"
        )
    if not isinstance(stamp, int) or isinstance(stamp, bool):
        raise MessageError(
            f"Sensor Server {name}: expected an integer 'timestamp' in ns, "
            f"got {stamp!r}"
        )
    if kind is SensorKind.ROTATION_VECTOR:
        return RotationSample(
            phone_ns=stamp,
            receive_ns=receive_ns,
            quat_xyzw=rotation_vector_quaternion(values),
        )
    return VectorSample(
        kind=kind,
        phone_ns=stamp,
        receive_ns=receive_ns,
        xyz=np.array(values[:3], dtype=np.float64),
    )


def _show(text: str | bytes, limit: int = 60) -> str:
    shown = repr(text[:limit])
    return shown + ("…" if len(text) > limit else "")
