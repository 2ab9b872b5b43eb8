"""Tuning structs the core takes (msgspec only, so config.py can nest them cheaply)."""

from __future__ import annotations

from typing import Literal

from mecanav.settings import NonNegative, Positive, Section


class OdometryParams(Section, frozen=True, kw_only=True):
    """How wheel odometry integrates and how fast its covariance grows.

    Variances grow with travelled distance (per wheel-distance metre), with
    turning, with time for the MPU yaw (gyro drift) and with the slip estimate:
    the part of the four wheel travels no rigid motion explains, plus (with MPU
    heading) the disagreement between encoder and MPU rotation.
    """

    heading_source: Literal["mpu", "encoders"] = "mpu"
    xy_var_per_m: NonNegative = 1.0e-4
    """m² of position variance per metre travelled (1 cm σ after 1 m)."""
    yaw_var_per_m: NonNegative = 4.0e-4
    """rad² per metre travelled, encoder heading."""
    yaw_var_per_rad: NonNegative = 1.0e-3
    """rad² per radian turned, encoder heading."""
    mpu_yaw_var_per_rad: NonNegative = 1.0e-5
    """rad² per radian turned, MPU heading (scale-factor error)."""
    mpu_yaw_var_per_s: NonNegative = 1.0e-7
    """rad² per second, MPU heading (DMP yaw drift)."""
    slip_var_per_m: NonNegative = 0.05
    """m² of position variance per metre of slip estimate."""
    slip_yaw_var_per_m: NonNegative = 0.5
    """rad² of yaw variance per metre of slip estimate (encoder heading)."""
    max_wheel_speed_mps: Positive = 3.0
    """A larger wheel speed between two packets means the counters were reset."""
