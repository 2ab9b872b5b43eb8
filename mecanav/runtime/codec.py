"""msgspec msgpack encoders and decoders, built once per message type."""

from __future__ import annotations

import functools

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


def encode(message: Message) -> bytes:
    return _encoder.encode(message)


@functools.cache
def decoder(message_type: type[Message]) -> msgspec.msgpack.Decoder:
    """The reusable decoder for ``message_type``."""
    return msgspec.msgpack.Decoder(message_type)


@functools.cache
def any_decoder() -> msgspec.msgpack.Decoder:
    """Decodes any mecanav message by its ``type`` tag."""
    return msgspec.msgpack.Decoder(AnyMessage)
