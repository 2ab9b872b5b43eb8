"""The 15-element state layout of robot_localization and its two_d_mode subset."""

from __future__ import annotations

from enum import IntEnum

import numpy as np

from ..config import STATE_SIZE


class S(IntEnum):
    """Index of each state member, robot_localization's ``StateMember*`` order.

    Velocities and accelerations are in ``base_link`` (the body frame), pose
    in the world frame, as robot_localization keeps them.
    """

    X = 0
    Y = 1
    Z = 2
    ROLL = 3
    PITCH = 4
    YAW = 5
    VX = 6
    VY = 7
    VZ = 8
    VROLL = 9
    VPITCH = 10
    VYAW = 11
    AX = 12
    AY = 13
    AZ = 14


#: Members two_d_mode keeps; the rest (z, roll, pitch and their rates, az)
#: are locked at zero, which is what robot_localization's forceTwoD achieves
#: with zero-valued pseudo-measurements.
PLANAR_MEMBERS = np.array(
    [S.X, S.Y, S.YAW, S.VX, S.VY, S.VYAW, S.AX, S.AY], dtype=np.intp
)
ALL_MEMBERS = np.arange(STATE_SIZE, dtype=np.intp)

#: Slices of the full state by kind.
POSE = slice(0, 6)
TWIST = slice(6, 12)
ACCELERATION = slice(12, 15)


class Layout:
    """Maps full-state members to positions in the filter's (sub-)state.

    Parameters
    ----------
    two_d_mode
        Keep only :data:`PLANAR_MEMBERS` (8 states) instead of all 15.
    """

    __slots__ = ("members", "size", "position", "angles")

    def __init__(self, two_d_mode: bool) -> None:
        self.members = PLANAR_MEMBERS if two_d_mode else ALL_MEMBERS
        self.size = len(self.members)
        position = np.full(STATE_SIZE, -1, dtype=np.intp)
        position[self.members] = np.arange(self.size)
        self.position = position
        angle_members = [m for m in (S.ROLL, S.PITCH, S.YAW) if position[m] >= 0]
        self.angles = np.array([position[m] for m in angle_members], dtype=np.intp)

    def kept(self, member: int) -> bool:
        """Whether full-state ``member`` is part of the filter's state."""
        return bool(self.position[member] >= 0)
