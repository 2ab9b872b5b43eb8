"""``mecanav record`` → ``mecanav play`` over real Zenoh on loopback.

The round trip must put the very bytes back on the same keys in the same
order; the JSON channels must validate against the exported JSON Schemas
(those ``mecanav schemas --json-schema`` prints).
"""

from __future__ import annotations

import json
import queue
import signal
import threading
import time

import jsonschema
import msgspec
import numpy as np
import pytest
from mcap.reader import make_reader

from mecanav.runtime import Node
from mecanav.runtime.codec import any_decoder, encode
from mecanav.tools.record import (
    JSON_ENCODING,
    RAW_ENCODING,
    RecordingError,
    read_messages,
    read_recording,
)
from schemas import (
    MESSAGE_TYPES,
    LaserScan,
    OccupancyGrid,
    Odometry,
    Pose,
    PoseWithCovariance,
    TransformStamped,
    Vector3,
)
from tests.conftest import free_port, loopback


def wait_line(stream, needle: str, timeout_s: float = 15.0) -> None:
    lines: queue.Queue = queue.Queue()
    threading.Thread(
        target=lambda: [lines.put(line) for line in stream], daemon=True
    ).start()
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            if needle in lines.get(timeout=0.2):
                return
        except queue.Empty:
            continue
    raise AssertionError(f"never printed {needle!r}")


def publish_session(node: Node) -> list[tuple[str, bytes]]:
    """Scans and odometry at 50 Hz, a transform now and then; what went out,
    in order.
    """
    sent = []
    for i in range(40):
        scan = LaserScan.from_arrays(
            np.full(90, 1.0 + i / 10, np.float32),
            stamp_ns=1_000_000_000 + i * 20_000_000,
            frame_id="laser",
            angle_increment=np.pi / 45,
        )
        odom = Odometry(
            stamp_ns=scan.stamp_ns,
            frame_id="odom",
            pose=PoseWithCovariance(pose=Pose.planar(0.01 * i, 0.0, 0.0)),
        )
        node.publish(node.keys.scan, scan)
        sent.append((node.keys.scan.expr, encode(scan)))
        node.publish(node.keys.odom, odom)
        sent.append((node.keys.odom.expr, encode(odom)))
        if i % 10 == 0:
            tf = TransformStamped(
                stamp_ns=scan.stamp_ns,
                frame_id="odom",
                child_frame_id="base_link",
                translation=Vector3(x=0.01 * i),
            )
            node.publish(node.keys.tf("odom", "base_link"), tf)
            sent.append((node.keys.tf("odom", "base_link").expr, encode(tf)))
        time.sleep(0.02)  # paced: 50 Hz
    return sent


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """Record a short session in a child process; the file and what was sent."""
    import subprocess
    import sys

    from tests.conftest import REPO

    path = tmp_path_factory.mktemp("rec") / "session.mcap"
    port = free_port()
    grid = OccupancyGrid.from_array(np.eye(8, dtype=np.int8) * 100, frame_id="map")
    with Node("source", loopback(listen_port=port)) as node:
        node.publish(node.keys.map, grid)  # latched, before the recorder joins
        recorder = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "mecanav",
                "record",
                str(path),
                "--no-multicast",
                "--connect",
                f"tcp/127.0.0.1:{port}",
            ],
            cwd=REPO,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            wait_line(recorder.stderr, "recording")
            # The recorder's subscription reaches us and its history query
            # fetches the latched map ahead of the session (no event of that
            # reaches this side: a fixed wait).
            node.wait(1.5)
            sent = publish_session(node)
            node.wait(0.5)
            recorder.send_signal(signal.SIGINT)
            assert recorder.wait(timeout=15) == 0
        finally:
            if recorder.poll() is None:
                recorder.kill()
    return path, [("robot/map", encode(grid)), *sent]


@pytest.mark.slow
def test_record_keeps_every_message_byte_for_byte_in_order(recording):
    path, expected = recording
    got = [(r.key, r.data) for r in read_recording(path)]
    assert got == expected


@pytest.mark.slow
def test_read_messages_decodes_every_message_in_order(recording):
    path, expected = recording
    got = list(read_messages(path))
    decode = any_decoder().decode
    assert [(m.key, m.message) for m in got] == [
        (key, decode(data)) for key, data in expected
    ]
    times = [m.log_time_ns for m in got]
    assert times == sorted(times)


@pytest.mark.slow
def test_read_messages_keeps_the_keys_asked_for_by_topic_or_whole_key(recording):
    path, expected = recording
    scans = [m.message for m in read_messages(path, keys=["scan"])]
    assert len(scans) == 40 and all(isinstance(m, LaserScan) for m in scans)
    assert [s.stamp_ns for s in scans] == [
        1_000_000_000 + i * 20_000_000 for i in range(40)
    ]
    picked = [
        m.key for m in read_messages(path, keys=["robot/odom", "tf/odom/base_link"])
    ]
    assert picked == [
        key for key, _ in expected if key in ("robot/odom", "robot/tf/odom/base_link")
    ]
    assert list(read_messages(path, keys=["cmd_vel"])) == []


def test_a_file_that_is_not_mcap_is_refused_by_name(tmp_path):
    path = tmp_path / "notes.mcap"
    path.write_bytes(b"a text file, not a recording")
    with pytest.raises(RecordingError, match="notes.mcap: expected an MCAP file"):
        list(read_messages(path))


def test_a_payload_that_is_not_a_mecanav_message_is_refused_with_its_key(tmp_path):
    from mcap.writer import Writer

    path = tmp_path / "foreign.mcap"
    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start()
        channel = writer.register_channel("robot/scan", RAW_ENCODING, schema_id=0)
        writer.add_message(channel, log_time=5, data=b"\xc1", publish_time=5)
        writer.finish()
    assert [r.data for r in read_recording(path)] == [b"\xc1"]
    with pytest.raises(RecordingError, match="robot/scan logged at 5 ns"):
        list(read_messages(path))


@pytest.mark.slow
def test_the_json_channels_validate_against_the_exported_schemas(recording):
    path, expected = recording
    # As `mecanav schemas --json-schema` writes them (JSON, so tuples are lists).
    _, components = msgspec.json.schema_components(MESSAGE_TYPES)
    components = json.loads(msgspec.json.encode(components))
    checked = 0
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        for schema, channel, message in reader.iter_messages():
            if channel.message_encoding != JSON_ENCODING:
                continue
            assert schema.encoding == "jsonschema"
            document = json.loads(schema.data)
            assert document["$defs"][schema.name] == components[schema.name]
            jsonschema.validate(json.loads(message.data), document)
            checked += 1
    assert checked == len(expected)


@pytest.mark.slow
def test_play_puts_the_same_bytes_back_in_order(recording, spawn):
    path, expected = recording
    port = free_port()
    got: queue.Queue = queue.Queue()
    with Node("listener", loopback(listen_port=port)) as node:
        node.session.declare_subscriber(
            "robot/**",
            lambda s: got.put((str(s.key_expr), s.payload.to_bytes())),
        )
        started = time.monotonic()
        player = spawn(
            "-m",
            "mecanav",
            "play",
            str(path),
            "--speed",
            "2",
            "--no-multicast",
            "--connect",
            f"tcp/127.0.0.1:{port}",
        )
        played = [got.get(timeout=20) for _ in expected]
        assert player.wait(timeout=20) == 0, player.stderr.read()
        elapsed_s = time.monotonic() - started
    assert played == expected
    recorded = list(read_recording(path))
    span_s = (recorded[-1].log_time_ns - recorded[0].log_time_ns) / 1e9
    assert elapsed_s >= span_s / 2, "play ran faster than --speed 2"


@pytest.mark.slow
def test_play_with_loop_starts_again(recording, spawn):
    path, expected = recording
    port = free_port()
    got: queue.Queue = queue.Queue()
    with Node("listener", loopback(listen_port=port)) as node:
        node.session.declare_subscriber(
            "robot/scan", lambda s: got.put(s.payload.to_bytes())
        )
        player = spawn(
            "-m",
            "mecanav",
            "play",
            str(path),
            "--speed",
            "10",
            "--loop",
            "--no-multicast",
            "--connect",
            f"tcp/127.0.0.1:{port}",
        )
        scans = [data for key, data in expected if key == "robot/scan"]
        twice = [got.get(timeout=20) for _ in range(2 * len(scans))]
        player.send_signal(signal.SIGINT)
        assert player.wait(timeout=10) == 0
    assert twice == scans + scans
