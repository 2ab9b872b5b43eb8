"""Planar poses and twists, and exact SE(2) integration of a constant twist."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Pose2:
    """A pose in the plane: metres and radians."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0


@dataclass(frozen=True, slots=True)
class Twist2:
    """Body-frame velocity: vx forward, vy left (m/s), wz counter-clockwise (rad/s)."""

    vx: float = 0.0
    vy: float = 0.0
    wz: float = 0.0


def wrap_angle(a: float) -> float:
    """An angle in [-π, π)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def integrate(pose: Pose2, twist: Twist2, dt_s: float) -> Pose2:
    """Move ``pose`` by the body twist held for ``dt_s``: the exact SE(2) exponential.

    With θ = wz·dt the body displacement is V(θ)·(vx, vy)·dt where
    V = [[sin θ/θ, −(1−cos θ)/θ], [(1−cos θ)/θ, sin θ/θ]] (Lynch & Park,
    *Modern Robotics*, §3.3.3), then rotated by the start heading.
    """
    theta = twist.wz * dt_s
    if abs(theta) < 1e-9:
        a, b = 1.0 - theta * theta / 6.0, theta / 2.0
    else:
        a, b = math.sin(theta) / theta, (1.0 - math.cos(theta)) / theta
    lx = (a * twist.vx - b * twist.vy) * dt_s
    ly = (b * twist.vx + a * twist.vy) * dt_s
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    return Pose2(
        x=pose.x + c * lx - s * ly,
        y=pose.y + s * lx + c * ly,
        yaw=wrap_angle(pose.yaw + theta),
    )
