"""The one robot description every service shares: geometry, encoders, mounts, limits.

Defaults are the seed robot's (thesis §2.2, §3.2; ``docs/devices.md``):
75 mm wheels, half wheelbase a = 0.1 m, half track b = 0.1 m, 48 960 encoder
counts per wheel turn (the thesis prints 49 860, a transposition), the
Delta-2A mounted 0.1 m behind the centre, 0.2 m up and turned by -90°.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from msgspec import Meta

from mecanav.settings import Positive, Section


class Mount(Section, frozen=True, kw_only=True):
    """A sensor's pose in ``base_link``: metres and radians (roll, pitch, yaw)."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0


class PhoneMount(Mount, frozen=True, kw_only=True):
    """Where the phone sits and how it is turned: a named preset or roll/pitch/yaw.

    ``flat``: lying screen up, top edge forward (yaw −90°, the phone's x axis
    pointing right). ``upright``: portrait, screen facing backwards, rear
    camera looking forward (roll 90°, yaw −90°). ``rpy``: the angles given.
    The one description of the mounting: imu_bridge rotates the phone's
    samples into base_link with it and the simulator places its phone by it.
    """

    preset: Literal["flat", "upright", "rpy"] = "flat"

    def __post_init__(self) -> None:
        if self.preset != "rpy" and (self.roll, self.pitch, self.yaw) != (0, 0, 0):
            raise ValueError(
                f"phone mount preset {self.preset!r} fixes the angles; "
                'set preset = "rpy" to give roll, pitch and yaw'
            )

    def resolved(self) -> Mount:
        """The mount with the preset's angles filled in."""
        roll, yaw = {
            "flat": (0.0, -math.pi / 2),
            "upright": (math.pi / 2, -math.pi / 2),
            "rpy": (self.roll, self.yaw),
        }[self.preset]
        pitch = self.pitch if self.preset == "rpy" else 0.0
        return Mount(x=self.x, y=self.y, z=self.z, roll=roll, pitch=pitch, yaw=yaw)


class Limits(Section, frozen=True, kw_only=True):
    """Velocity and acceleration limits of the base (seed move_base §6.3.1)."""

    max_vel_x: Positive = 0.7
    max_vel_y: Positive = 0.7
    max_vel_theta: Positive = 1.0
    acc_lim_x: Positive = 5.0
    acc_lim_y: Positive = 5.0
    acc_lim_theta: Positive = 6.0


class Footprint(Section, frozen=True, kw_only=True):
    """Rectangular footprint centred on ``base_link`` (seed: 0.4 × 0.4 m)."""

    length_m: Positive = 0.4
    width_m: Positive = 0.4


class RobotDescription(Section, frozen=True, kw_only=True):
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
    phone: PhoneMount = PhoneMount(z=0.2)

    @property
    def wheel_radius_m(self) -> float:
        return self.wheel_diameter_m / 2.0

    @property
    def metres_per_count(self) -> float:
        return math.pi * self.wheel_diameter_m / self.counts_per_rev
