"""The one robot description every service shares: geometry, encoders, mounts, limits.

Defaults are the seed robot's (thesis §2.2, §3.2; ``reference/devices.md``):
75 mm wheels, half wheelbase a = 0.1 m, half track b = 0.1 m, 48 960 encoder
counts per wheel turn (the thesis prints 49 860, a transposition), the
Delta-2A mounted 0.1 m behind the centre, 0.2 m up and turned by -90°.
"""

from __future__ import annotations

import math
from typing import Annotated

import msgspec
from msgspec import Meta

Positive = Annotated[float, Meta(gt=0.0)]
NonNegative = Annotated[float, Meta(ge=0.0)]


class Mount(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """A sensor's pose in ``base_link``: metres and radians (roll, pitch, yaw)."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0


class Limits(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """Velocity and acceleration limits of the base (seed move_base §6.3.1)."""

    max_vel_x: Positive = 0.7
    max_vel_y: Positive = 0.7
    max_vel_theta: Positive = 1.0
    acc_lim_x: Positive = 5.0
    acc_lim_y: Positive = 5.0
    acc_lim_theta: Positive = 6.0


class Footprint(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """Rectangular footprint centred on ``base_link`` (seed: 0.4 × 0.4 m)."""

    length_m: Positive = 0.4
    width_m: Positive = 0.4


class RobotDescription(
    msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True
):
    """Geometry of the mecanum base and where its sensors sit.

    Wheel order everywhere is the seed's: 1 front-left, 2 front-right,
    3 rear-left, 4 rear-right.
    """

    wheel_diameter_m: Positive = 0.075
    half_wheelbase_m: Positive = 0.1
    half_track_m: Positive = 0.1
    counts_per_rev: Annotated[int, Meta(gt=0)] = 48_960
    limits: Limits = Limits()
    footprint: Footprint = Footprint()
    laser: Mount = Mount(x=-0.1, z=0.2, yaw=-math.pi / 2)
    imu: Mount = Mount(z=0.2)
    phone: Mount = Mount(z=0.2)

    @property
    def wheel_radius_m(self) -> float:
        return self.wheel_diameter_m / 2.0

    @property
    def metres_per_count(self) -> float:
        return math.pi * self.wheel_diameter_m / self.counts_per_rev
