"""What a node's input loop yields: samples, refusals, timer ticks and service calls."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from schemas import Message, Response


@dataclass(frozen=True)
class Sample:
    """A decoded message that arrived on ``key``."""

    key: str
    message: Message


@dataclass(frozen=True)
class Refused:
    """A sample on ``key`` that decoded but was refused (``schemas.checks``):
    no handler sees its message; a loop that must react to a bad command
    (the base stops) matches this."""

    key: str
    problem: str


@dataclass(frozen=True)
class Tick:
    """The node's timer fired; ``now_ns`` is its clock's time."""

    now_ns: int


@dataclass(frozen=True)
class Call:
    """A request to one of the node's queryables; answer it with ``reply``."""

    key: str
    request: Message
    _send: Callable[[Response], None]

    def reply(self, response: Response) -> None:
        self._send(response)
