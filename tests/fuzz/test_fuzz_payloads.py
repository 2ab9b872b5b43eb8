"""msgspec payloads on every key: garbage decodes to a message or a msgspec
error, never anything else; and a node fed garbage on its inputs drops and
counts it, and keeps serving good messages.

``tests/schemas/test_schemas_fuzz.py`` checks each type briefly; here every
key of a robot is fuzzed with the CI budget.
"""

from __future__ import annotations

import random
import threading

import msgspec
import pytest
from hypothesis import given

import schemas
from mecanav.runtime import Node
from mecanav.runtime.codec import any_decoder, decoder, encode
from schemas import Keys, TwistStamped
from tests.conftest import free_port, loopback, wait_matched, wait_until
from tests.fuzz.conftest import FUZZ, RNGS, TIMEOUT_S, generate

pytestmark = pytest.mark.timeout(TIMEOUT_S)

KEYS = Keys("robot")
TOPICS = [*KEYS.topics(), KEYS.tf("odom", "base_link"), KEYS.status("lidar")]
SEEDS = [encode(t()) for t in schemas.MESSAGE_TYPES]
DECODERS = {t.expr: decoder(t.type).decode for t in TOPICS}
REQUESTS = {s.expr: decoder(s.request).decode for s in KEYS.services()}
ALL_KEYS = sorted({**DECODERS, **REQUESTS})


@FUZZ
@given(rng=RNGS)
def test_garbage_on_any_key_is_a_message_or_a_msgspec_error(rng):
    key = rng.choice(ALL_KEYS)
    payload = generate(SEEDS, rng, max_noise=256)
    decode = DECODERS.get(key) or REQUESTS[key]
    for attempt in (decode, any_decoder().decode):
        try:
            message = attempt(payload)
        except (msgspec.DecodeError, msgspec.ValidationError):
            continue
        assert attempt(encode(message)) == message


@pytest.mark.slow
def test_a_node_drops_and_counts_garbage_and_keeps_taking_good_messages():
    """Raw garbage put on cmd_vel between good commands (as a broken or
    hostile peer would) reaches the subscriber's decoder, is counted in
    ``node.malformed``, and every good command still arrives."""
    rng = random.Random(0)
    port = free_port()
    got: list[TwistStamped] = []
    lock = threading.Lock()
    with (
        Node("base_driver", loopback(listen_port=port)) as driver,
        Node("fuzzer", loopback(connect_port=port)) as fuzzer,
    ):

        def on_command(message: TwistStamped) -> None:
            with lock:
                got.append(message)

        driver.subscribe(driver.keys.cmd_vel, on_command)
        wait_matched(
            fuzzer.session,
            fuzzer.keys.cmd_vel.expr,
            "the fuzzer to be told of base_driver's cmd_vel subscriber",
        )
        raw = fuzzer.session.declare_publisher(fuzzer.keys.cmd_vel.expr)
        garbage = 0
        for i in range(500):
            payload = rng.randbytes(rng.randint(0, 64))
            try:
                decoder(TwistStamped).decode(payload)
            except (msgspec.DecodeError, msgspec.ValidationError):
                raw.put(payload)
                garbage += 1
            if i % 10 == 0:
                fuzzer.publish(fuzzer.keys.cmd_vel, TwistStamped(stamp_ns=i))

        def arrived() -> tuple[int, int]:
            with lock:
                return len(got), driver.malformed.get(driver.keys.cmd_vel.expr, 0)

        wait_until(
            f"50 commands and {garbage} malformed payloads at base_driver",
            lambda: arrived() == (50, garbage),
            20.0,
            poll_s=0.05,
            details=lambda: f"got (commands, malformed) = {arrived()}",
        )
        raw.undeclare()
    assert [m.stamp_ns for m in got] == list(range(0, 500, 10))
    assert driver.malformed[driver.keys.cmd_vel.expr] == garbage
