"""The mecanum base: PWM → first-order motors → slipping wheels → body twist; encoders.

Kinematics are the seed's (thesis §2.2 and its Arduino code), wheel order
1 front-left, 2 front-right, 3 rear-left, 4 rear-right, k = a + b::

    v1 = vx − vy − k·wz        vx = ( v1 + v2 + v3 + v4) / 4
    v2 = vx + vy + k·wz        vy = (−v1 + v2 + v3 − v4) / 4
    v3 = vx + vy − k·wz        wz = (−v1 + v2 − v3 + v4) / (4k)
    v4 = vx − vy + k·wz

The forward map is the pseudo-inverse of the inverse one (the 3-row matrix
the seed's code uses, not the thesis's printed 4-row one).
"""

from __future__ import annotations

import math

import numpy as np

from mecanav.robot import RobotDescription
from mecanav.se2 import Pose2, Twist2

from ..config import MotorConfig, SlipConfig
from .errors import CommandError

PWM_MAX = 255


def inverse_kinematics(twist: Twist2, k_m: float) -> np.ndarray:
    """Wheel rim speeds (m/s, order 1..4) for a body twist; ``k_m`` = a + b."""
    vx, vy, wk = twist.vx, twist.vy, twist.wz * k_m
    return np.array([vx - vy - wk, vx + vy + wk, vx + vy - wk, vx - vy + wk])


def forward_kinematics(rim_m_s: np.ndarray, k_m: float) -> Twist2:
    """Body twist from the four wheels' ground speeds (m/s); ``k_m`` = a + b."""
    v1, v2, v3, v4 = np.asarray(rim_m_s, dtype=float).tolist()
    return Twist2(
        vx=(v1 + v2 + v3 + v4) / 4.0,
        vy=(-v1 + v2 + v3 - v4) / 4.0,
        wz=(-v1 + v2 - v3 + v4) / (4.0 * k_m),
    )


class MecanumBase:
    """Four motors, their wheels' slip and their quadrature encoders.

    ``step(pwm, dt_s, pose)`` advances the motors and returns the body twist the
    slipping wheels produce; the caller moves the robot (and checks collisions).
    ``stall()`` stops the wheels dead, as a robot pushed against a wall does.
    """

    def __init__(
        self,
        robot: RobotDescription,
        motor: MotorConfig,
        slip: SlipConfig,
        rng: np.random.Generator,
    ) -> None:
        self.robot = robot
        self.motor = motor
        self.slip = slip
        self.rng = rng
        self.k_m = robot.half_wheelbase_m + robot.half_track_m
        self.wheel_speed_rad_s = np.zeros(4)
        self.wheel_angle_rad = np.zeros(4)
        self.slip_ratio = np.full(4, slip.mean)
        self._counts_per_rad = robot.counts_per_rev / (2.0 * math.pi)

    def _slip_mean(self, pose: Pose2) -> float:
        for patch in self.slip.patches:
            if (
                patch.x_min <= pose.x <= patch.x_max
                and patch.y_min <= pose.y <= patch.y_max
            ):
                return patch.slip_mean
        return self.slip.mean

    def step(self, pwm: np.ndarray, dt_s: float, pose: Pose2) -> Twist2:
        """Advance ``dt_s`` under ``pwm`` (4 values, −255..255); return the twist.

        Motor: ω' = (K·u − ω)/τ with u = pwm/255 (0 inside the dead band),
        solved exactly over the step; the wheel angle is its exact integral.
        Slip: s ← m + (s − m)·φ + σ·√(1 − φ²)·n, φ = e^(−dt/τs) (an
        Ornstein-Uhlenbeck process per wheel); ground speed (1 − s)·ω·r.
        """
        u = np.asarray(pwm, dtype=float)
        if u.shape != (4,) or not np.all(np.isfinite(u)):
            raise CommandError(f"pwm: expected 4 finite values, got {u!r}")
        if np.any(np.abs(u) > PWM_MAX):
            raise CommandError(f"pwm: expected -255..255, got {u.tolist()}")
        u = np.where(np.abs(u) < self.motor.deadband_pwm, 0.0, u)
        target = self.motor.full_pwm_speed_rad_s * u / PWM_MAX
        tau = self.motor.time_constant_s
        decay = math.exp(-dt_s / tau)
        w0 = self.wheel_speed_rad_s
        w1 = target + (w0 - target) * decay
        self.wheel_angle_rad = self.wheel_angle_rad + (
            target * dt_s + (w0 - target) * tau * (1.0 - decay)
        )
        self.wheel_speed_rad_s = w1

        mean = self._slip_mean(pose)
        phi = math.exp(-dt_s / self.slip.correlation_time_s)
        noise = self.rng.standard_normal(4)
        self.slip_ratio = (
            mean
            + (self.slip_ratio - mean) * phi
            + self.slip.std * math.sqrt(1.0 - phi * phi) * noise
        )
        s = np.clip(self.slip_ratio, -0.5, 0.99)
        # Average wheel speed over the step, so a step's motion matches its encoder.
        mean_w = target + (w0 - target) * tau * (1.0 - decay) / dt_s
        ground = (1.0 - s) * mean_w * self.robot.wheel_radius_m
        return forward_kinematics(ground, self.k_m)

    def stall(self, wheel_angle_rad: np.ndarray) -> None:
        """Stop the wheels dead at ``wheel_angle_rad`` (blocked by an obstacle)."""
        self.wheel_speed_rad_s = np.zeros(4)
        self.wheel_angle_rad = np.array(wheel_angle_rad, dtype=float)

    def encoder_counts(self) -> np.ndarray:
        """Quadrature counts per wheel (int64), 48 960 per turn by default."""
        return np.floor(self.wheel_angle_rad * self._counts_per_rad).astype(np.int64)
