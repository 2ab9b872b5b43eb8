"""The teleop dead-man: a command lives only while the operator keeps sending it."""

from __future__ import annotations

from schemas import Twist


class Deadman:
    """Holds the operator's twist; ends it on release or silence.

    ``step`` is called at the command rate and says what to publish: the held
    twist while alive, one zero twist when it ends, then nothing (so teleop
    does not fight the planner once the operator lets go).

    Parameters
    ----------
    timeout_ns:
        A twist not renewed within this long ends, as if released.
    """

    def __init__(self, timeout_ns: int) -> None:
        self._timeout_ns = timeout_ns
        self._twist: Twist | None = None
        self._owner: object = None
        self._renewed_ns = 0
        self._stop_pending = False

    @property
    def active(self) -> bool:
        return self._twist is not None

    def hold(self, twist: Twist, now_ns: int, owner: object = None) -> None:
        """The operator (``owner``, e.g. a browser tab) commands ``twist``."""
        self._twist = twist
        self._owner = owner
        self._renewed_ns = now_ns
        self._stop_pending = False

    def release(self, owner: object = None) -> None:
        """Stop, if ``owner`` holds the command (None: whoever holds it)."""
        if self._twist is None or (owner is not None and owner != self._owner):
            return
        self._twist = None
        self._stop_pending = True

    def step(self, now_ns: int) -> Twist | None:
        """The twist to publish now, or None to publish nothing."""
        if self._twist is not None and now_ns - self._renewed_ns > self._timeout_ns:
            self.release()
        if self._twist is not None:
            return self._twist
        if self._stop_pending:
            self._stop_pending = False
            return Twist()
        return None
