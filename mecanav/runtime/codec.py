"""msgspec msgpack encoders and decoders, built once per message type."""

from __future__ import annotations

import functools
from typing import Any, Generic, TypeVar

import msgspec
import numpy as np

from schemas import AnyMessage, Message


def _numpy_scalars(value: object) -> object:
    """Let numpy scalars (``np.float64(0.1)``) stand where a float or int goes."""
    if isinstance(value, np.generic):
        return value.item()
    # msgspec passes a hook's exception through as it is: the TypeError it
    # raises itself for a type it cannot encode.
    raise TypeError(f"cannot encode {type(value).__name__}")


_encoder = msgspec.msgpack.Encoder(enc_hook=_numpy_scalars)
M = TypeVar("M", bound=Message)


def encode(message: Message) -> bytes:
    return _encoder.encode(message)


class _NoMessage(msgspec.Struct, frozen=True, tag="", tag_field="type"):
    """Never a message: beside it in a union, a message's ``type`` tag is
    required. Decoded into one tagged type alone, msgspec takes a payload
    with no tag at all (a Pose, ``{}``) as that type with its defaults, so a
    stray map would be a default request (the odometry reset to 0)."""


class TypedDecoder(Generic[M]):
    """Decodes payloads of one message type; one without its ``type`` tag,
    or with another's, is a ``msgspec.ValidationError``."""

    def __init__(self, message_type: type[M]) -> None:
        self.type = message_type
        self._decoder = msgspec.msgpack.Decoder(message_type | _NoMessage)

    def decode(self, data: bytes) -> M:
        message = self._decoder.decode(data)
        if isinstance(message, _NoMessage):
            raise msgspec.ValidationError(
                f"Expected `{self.type.__name__}`, got the tag '' - at `$.type`"
            )
        return message


def decoder(message_type: type[M]) -> TypedDecoder[M]:
    """The reusable decoder for ``message_type``."""
    return _decoder(message_type)


@functools.cache
def _decoder(message_type: type[Message]) -> TypedDecoder[Any]:
    # Cached apart from decoder(): functools.cache's wrapper would lose M.
    return TypedDecoder(message_type)


@functools.cache
def any_decoder() -> msgspec.msgpack.Decoder:
    """Decodes any mecanav message by its ``type`` tag."""
    return msgspec.msgpack.Decoder(AnyMessage)
