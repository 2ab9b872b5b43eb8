"""Any bytes at all, on any key, are either a message or a msgspec error."""

from __future__ import annotations

import msgspec
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import schemas
from mecanav.runtime.codec import any_decoder, decoder, encode

# Valid payloads with a few bytes changed reach deeper than pure noise.
valid = [encode(t()) for t in schemas.MESSAGE_TYPES]


@st.composite
def payloads(draw):
    if draw(st.booleans()):
        return draw(st.binary(max_size=256))
    data = bytearray(draw(st.sampled_from(valid)))
    for _ in range(draw(st.integers(1, 4))):
        if data:
            data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
    return bytes(data[: draw(st.integers(0, len(data)))])


@pytest.mark.parametrize(
    "message_type", schemas.MESSAGE_TYPES, ids=lambda t: t.__name__
)
@settings(max_examples=150, deadline=None)
@given(payload=payloads())
def test_decoding_garbage_raises_only_msgspec_errors(message_type, payload):
    for decode in (decoder(message_type).decode, any_decoder().decode):
        try:
            message = decode(payload)
        except (msgspec.DecodeError, msgspec.ValidationError):
            continue
        # Whatever decodes must re-encode: no half-built message escapes.
        assert decode(encode(message)) == message
