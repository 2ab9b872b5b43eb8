"""Phone-app wire formats: HyperIMU CSV lines and Sensor Server JSON messages.

Formats per ``docs/devices.md``: HyperIMU sends one CSV line per sample,
3 values per enabled sensor in the app's order, optionally led by a Unix
millisecond timestamp; Sensor Server sends ``{"values", "timestamp",
"accuracy"}`` per sensor (plus ``"type"`` on its multi-sensor endpoint), with
the rotation vector as ``[x, y, z, w, heading_accuracy]``.
"""

from __future__ import annotations

import json
from collections.abc import Sequence

import numpy as np

from .imu import ImuSample

ANDROID_TYPES = {
    "accelerometer": "android.sensor.accelerometer",
    "gyroscope": "android.sensor.gyroscope",
    "rotation_vector": "android.sensor.rotation_vector",
}
# SensorManager.SENSOR_STATUS_ACCURACY_HIGH
ACCURACY_HIGH = 3


def rotation_vector(sample: ImuSample) -> np.ndarray:
    """Android's (x, y, z, w) of an orientation: the same, with w ≥ 0."""
    q = np.asarray(sample.orientation, dtype=float)
    return -q if q[3] < 0 else q


def _values(sample: ImuSample, sensor: str) -> np.ndarray:
    if sensor == "accelerometer":
        return sample.accel_m_s2
    if sensor == "gyroscope":
        return sample.gyro_rad_s
    if sensor == "rotation_vector":
        return rotation_vector(sample)[:3]
    raise ValueError(f"sensor: expected one of {sorted(ANDROID_TYPES)}, got {sensor!r}")


def hyperimu_line(
    sample: ImuSample,
    sensors: Sequence[str],
    *,
    unix_ms: int | None,
    line_end: str = "\r\n",
) -> bytes:
    """One HyperIMU CSV line: ``[unix_ms,]`` then 3 values per sensor in order."""
    fields = [] if unix_ms is None else [str(int(unix_ms))]
    for sensor in sensors:
        fields.extend(f"{v:.6f}" for v in _values(sample, sensor))
    return (",".join(fields) + line_end).encode("ascii")


def sensorserver_messages(
    sample: ImuSample,
    *,
    timestamp_ns: int,
    multi: bool = True,
    heading_accuracy_rad: float = 0.0,
) -> list[bytes]:
    """JSON messages for accelerometer, gyroscope and rotation vector, in that order."""
    out = []
    for sensor, android_type in ANDROID_TYPES.items():
        if sensor == "rotation_vector":
            values = [*rotation_vector(sample).tolist(), heading_accuracy_rad]
        else:
            values = _values(sample, sensor).tolist()
        msg: dict[str, object] = {
            "values": values,
            "timestamp": int(timestamp_ns),
            "accuracy": ACCURACY_HIGH,
        }
        if multi:
            msg["type"] = android_type
        out.append(json.dumps(msg, separators=(",", ":")).encode("utf-8"))
    return out
