"""``mecanav teleop``: drive the robot from a terminal, as ROS's
``teleop_twist_keyboard`` does (the seed drove it so, thesis §3.3, §5).

Keys (shift for holonomic strafing)::

    u i o        U I O
    j k l        J K L
    m , .        M < >

    q/z  all speeds ×1.1 / ×0.9
    w/x  linear speed ×1.1 / ×0.9
    e/c  angular speed ×1.1 / ×0.9
    any other key stops; Ctrl-C stops the robot and exits
"""

from __future__ import annotations

import os
import select
import sys
import termios
import time
import tty
from dataclasses import dataclass, replace

from mecanav.robot import Limits
from mecanav.runtime import Node
from schemas import Twist, TwistStamped, Vector3, frames

# (forward, left, counter-clockwise) direction of each key, as teleop_twist_keyboard.
MOVES: dict[str, tuple[int, int, int]] = {
    "i": (1, 0, 0),
    "o": (1, 0, -1),
    "j": (0, 0, 1),
    "l": (0, 0, -1),
    "u": (1, 0, 1),
    ",": (-1, 0, 0),
    ".": (-1, 0, 1),
    "m": (-1, 0, -1),
    "O": (1, -1, 0),
    "I": (1, 0, 0),
    "J": (0, 1, 0),
    "L": (0, -1, 0),
    "U": (1, 1, 0),
    "<": (-1, 0, 0),
    ">": (-1, -1, 0),
    "M": (-1, 1, 0),
}
# (linear factor, angular factor) of each speed key.
SPEEDS: dict[str, tuple[float, float]] = {
    "q": (1.1, 1.1),
    "z": (0.9, 0.9),
    "w": (1.1, 1.0),
    "x": (0.9, 1.0),
    "e": (1.0, 1.1),
    "c": (1.0, 0.9),
}
CTRL_C = "\x03"


@dataclass(frozen=True)
class KeyState:
    """Where the keys have left the command: a direction and two speeds."""

    forward: int = 0
    left: int = 0
    turn: int = 0
    speed_mps: float = 0.5
    turn_radps: float = 1.0

    def twist(self) -> Twist:
        return Twist(
            linear=Vector3(
                x=self.forward * self.speed_mps, y=self.left * self.speed_mps
            ),
            angular=Vector3(z=self.turn * self.turn_radps),
        )


def press(state: KeyState, key: str, limits: Limits) -> KeyState:
    """The state after ``key``: a move key sets the direction, a speed key
    scales the speeds (within the robot's limits, direction kept), and any
    other key stops.
    """
    if key in MOVES:
        forward, left, turn = MOVES[key]
        return replace(state, forward=forward, left=left, turn=turn)
    if key in SPEEDS:
        linear, angular = SPEEDS[key]
        return replace(
            state,
            speed_mps=min(
                state.speed_mps * linear, max(limits.max_vel_x, limits.max_vel_y)
            ),
            turn_radps=min(state.turn_radps * angular, limits.max_vel_theta),
        )
    return replace(state, forward=0, left=0, turn=0)


class _Terminal:
    """stdin in cbreak mode (no line buffering, no echo) while in use, with
    Ctrl-C read as a key (ISIG off), so the loop stops the robot itself.
    """

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self._saved = termios.tcgetattr(fd) if os.isatty(fd) else None

    def __enter__(self) -> _Terminal:
        if self._saved is not None:
            tty.setcbreak(self.fd, termios.TCSANOW)
            mode = termios.tcgetattr(self.fd)
            mode[tty.LFLAG] &= ~termios.ISIG
            termios.tcsetattr(self.fd, termios.TCSANOW, mode)
        return self

    def __exit__(self, *exc_info) -> None:
        if self._saved is not None:
            termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)

    def key(self, timeout_s: float) -> str | None:
        """One key pressed within ``timeout_s``, else None; "" at end of input."""
        ready, _, _ = select.select([self.fd], [], [], max(0.0, timeout_s))
        if not ready:
            return None
        return os.read(self.fd, 1).decode(errors="replace")


def teleop(
    node: Node,
    limits: Limits,
    rate_hz: float = 10.0,
    speed_mps: float = 0.5,
    turn_radps: float = 1.0,
    key_timeout_s: float = 0.0,
    stdin_fd: int = 0,
) -> int:
    """Publish ``cmd_vel`` at ``rate_hz`` from the keys pressed until Ctrl-C.

    With ``key_timeout_s`` > 0 the robot also stops when no key came for that
    long (a terminal cannot tell that a key was let go, only that it stopped
    repeating).
    """
    publisher = node.publisher(node.keys.cmd_vel)
    state = KeyState(speed_mps=speed_mps, turn_radps=turn_radps)
    period_s = 1.0 / rate_hz

    def publish(twist: Twist) -> None:
        publisher.put(
            TwistStamped(
                stamp_ns=node.clock.now_ns(), frame_id=frames.BASE_LINK, twist=twist
            )
        )

    with _Terminal(stdin_fd) as terminal:
        # Only now: keys typed before the terminal was set up are kept, and
        # the banner tells that they will be read.
        print(__doc__.split("\n\n", 1)[1].rstrip(), flush=True)
        print(_speeds(state), flush=True)
        next_s = time.monotonic()
        last_key_s = time.monotonic()
        while not node.stopping:
            key = terminal.key(next_s - time.monotonic())
            if key == CTRL_C or key == "":
                break
            now_s = time.monotonic()
            if key is not None:
                last_key_s = now_s
                before = state
                state = press(state, key, limits)
                if (state.speed_mps, state.turn_radps) != (
                    before.speed_mps,
                    before.turn_radps,
                ):
                    print(_speeds(state), flush=True)
                next_s = now_s  # answer a key at once
            elif key_timeout_s > 0 and now_s - last_key_s > key_timeout_s:
                state = press(state, "k", limits)
            if now_s >= next_s:
                publish(state.twist())
                next_s = now_s + period_s
    publish(Twist())
    node.wait(0.2)  # let the stop leave before the session closes
    print("stopped", file=sys.stderr, flush=True)
    return 0


def _speeds(state: KeyState) -> str:
    return (
        f"currently: speed {state.speed_mps:.2f} m/s, turn {state.turn_radps:.2f} rad/s"
    )
