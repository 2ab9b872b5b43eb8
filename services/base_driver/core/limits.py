"""cmd_vel shaping: clamp to the base's velocity and acceleration limits, time out."""

from __future__ import annotations

import math

from mecanav.robot import Limits
from services.base_driver.core.kinematics import Twist2D


def _clamp(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


class VelocityLimiter:
    """Clamps each axis to ±max and its change to ±acc·dt from the last output.

    An axis commanded a value that is not finite is commanded 0: its output
    stays finite, so the next command is limited from where the base is.

    ``limits`` is the shared robot description's (seed move_base §6.3.1).
    """

    def __init__(self, limits: Limits) -> None:
        self._l = limits
        self._last = Twist2D()

    def reset(self) -> None:
        """Forget the last output (the base is known to be at rest)."""
        self._last = Twist2D()

    def limit(self, cmd: Twist2D, dt_s: float) -> Twist2D:
        """The twist to send ``dt_s`` seconds after the previous one."""
        lim = self._l
        dt = max(dt_s, 0.0)
        last = self._last
        out = Twist2D(
            vx_mps=self._axis(
                cmd.vx_mps, last.vx_mps, lim.max_vel_x, lim.acc_lim_x, dt
            ),
            vy_mps=self._axis(
                cmd.vy_mps, last.vy_mps, lim.max_vel_y, lim.acc_lim_y, dt
            ),
            wz_rad_s=self._axis(
                cmd.wz_rad_s, last.wz_rad_s, lim.max_vel_theta, lim.acc_lim_theta, dt
            ),
        )
        self._last = out
        return out

    @staticmethod
    def _axis(want: float, last: float, vmax: float, amax: float, dt: float) -> float:
        v = _clamp(want, -vmax, vmax) if math.isfinite(want) else 0.0
        step = amax * dt
        return _clamp(v, last - step, last + step)


class CommandTimeout:
    """Expires once no command came for ``timeout_s`` (the driver then sends zero)."""

    def __init__(self, timeout_s: float) -> None:
        self._timeout_ns = int(timeout_s * 1e9)
        self._last_ns: int | None = None

    def feed(self, stamp_ns: int) -> None:
        """A command arrived at ``stamp_ns``."""
        self._last_ns = stamp_ns

    def expired(self, now_ns: int) -> bool:
        """Whether the last command is older than the timeout (or there was none)."""
        return self._last_ns is None or now_ns - self._last_ns >= self._timeout_ns
