"""The fusion core: an EKF with robot_localization's semantics, numpy only.

Public surface: :class:`Ekf` and the measurement / state structs.

Exceptions::

    FusionError
    ├── ConfigError            configuration cannot build a filter
    ├── UnknownSensorError     measurement for an input that is not configured
    ├── MeasurementShapeError  arrays of the wrong shape (a caller's bug)
    └── BadPoseError           set_pose with a wrong shape or NaN/inf

Bad *values* (NaN, inf, outliers, late or out-of-order stamps) are not
exceptions: they are refused and counted in :meth:`Ekf.sensor_status`.
"""

from .ekf import Ekf
from .errors import (
    BadPoseError,
    ConfigError,
    FusionError,
    MeasurementShapeError,
    UnknownSensorError,
)
from .layout import STATE_SIZE, S
from .measurements import (
    FilterState,
    ImuMeasurement,
    Measurement,
    OdomMeasurement,
    PoseMeasurement,
    SensorStatus,
    SetPose,
    TwistMeasurement,
)

__all__ = [
    "STATE_SIZE",
    "BadPoseError",
    "ConfigError",
    "Ekf",
    "FilterState",
    "FusionError",
    "ImuMeasurement",
    "Measurement",
    "MeasurementShapeError",
    "OdomMeasurement",
    "PoseMeasurement",
    "S",
    "SensorStatus",
    "SetPose",
    "TwistMeasurement",
    "UnknownSensorError",
]
