"""Hostile inputs: what ``mecanav bench hostile`` sends, and the whole bench
against the real simulated stack (no input may crash, move or be taken)."""

from __future__ import annotations

import math

import msgspec
import pytest

from harness import hostile
from mecanav.runtime.codec import decoder, encode
from schemas import (
    Pose,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
    ResetOdometryRequest,
    SaveMapRequest,
    TwistStamped,
)


def _decoded(payload: bytes) -> dict | None:
    try:
        return msgspec.msgpack.decode(payload)
    except msgspec.DecodeError:
        return None


def test_every_number_of_a_message_gets_nan_inf_and_huge():
    message = PoseWithCovarianceStamped(
        pose=PoseWithCovariance(pose=Pose.planar(1.0, 2.0, 3.0), covariance=(0.0,) * 36)
    )
    payloads = dict(hostile.bad_payloads(message, Pose()))
    for leaf in ("pose.pose.position.x", "pose.pose.orientation.w"):
        for bad in ("nan", "inf", "-inf", "1000000000000.0"):
            doc = _decoded(payloads[f"{leaf}={bad}"])
            node = doc
            for key in leaf.split("."):
                node = node[key]
            assert math.isnan(node) if bad == "nan" else node == float(bad)
    assert "pose.covariance=[0.0, 0.0, 0.0, 0.0, 0.0]" in payloads
    good = encode(message)
    cuts = [w for w in payloads if w.startswith("cut at byte")]
    assert len(cuts) == len(good)  # every truncation of a valid payload


def test_a_path_field_gets_names_that_escape_or_name_no_file():
    payloads = dict(hostile.bad_payloads(SaveMapRequest(path="m"), Pose()))
    for bad in ("''", "'../../x'", "'/root/x'", "'a\\x00b'", "'dir/'"):
        assert f"path={bad}" in payloads


@pytest.mark.parametrize("payload", [{}, {"pose": {}}, {"type": ""}])
def test_a_payload_without_its_type_tag_is_no_request(payload):
    # Before, {} decoded as a default ResetOdometryRequest: a reset to 0.
    with pytest.raises(msgspec.ValidationError, match="type"):
        decoder(ResetOdometryRequest).decode(msgspec.msgpack.encode(payload))
    assert decoder(TwistStamped).decode(encode(TwistStamped())) == TwistStamped()


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.needs_firmware
def test_the_stack_survives_every_bad_input_without_moving_or_taking_one():
    lines: list[str] = []
    metrics = hostile.run(lines.append)
    figures = {name: m.value for name, m in metrics.items()}
    assert figures["inputs_tried"] >= 5000
    assert figures["service_exits"] == 0, lines
    assert figures["unexpected_motion_m"] < 1e-3, lines
    assert figures["accepted_bad"] == 0, [line for line in lines if "accept" in line]
