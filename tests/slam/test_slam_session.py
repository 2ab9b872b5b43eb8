"""Session files: a resumed session maps on exactly as if it had never
stopped, and a damaged file is a clear SessionError, never a crash."""

from __future__ import annotations

import hashlib
import math
import struct
import zlib

import msgspec
import numpy as np
import pytest
from slam_synthetic import cast, room

from mecanav.se2 import Pose2
from services.slam.config import (
    LoopClosureConfig,
    OptimizerConfig,
    SlamConfig,
    SubmapConfig,
)
from services.slam.core import Slam
from services.slam.session import (
    FORMAT_VERSION,
    MAGIC,
    SessionError,
    decode_session,
    load_session,
    save_session,
)

ANGLES = np.linspace(-math.pi, math.pi, 360, endpoint=False)
# Small submaps and eager optimisation so that a short log already has
# finished submaps, loop closures and solves before the split.
CFG = SlamConfig(
    laser_min_dist=0.13,
    laser_max_dist=8.0,
    map_size=256,
    submaps=SubmapConfig(keyframes_per_submap=6),
    loop_closure=LoopClosureConfig(local_gap_keyframes=4, retry_after_keyframes=2),
    optimizer=OptimizerConfig(optimize_every_n_closures=2),
)


def _scan(k: int):
    """Scan k of a lap around the room with odometry that drifts 1 % in scale."""
    t = 2 * math.pi * k / 60
    pose = np.array([2.0 * math.cos(t), 1.5 * math.sin(t), t + math.pi / 2])
    odom = Pose2(1.01 * pose[0], 1.01 * pose[1], float(pose[2]))
    return 10**9 + k * 140_000_000, cast(room(), pose, ANGLES, 8.0), odom


def _feed(slam: Slam, ks) -> None:
    for k in ks:
        stamp, ranges, odom = _scan(k)
        slam.add_scan(stamp, ranges, ANGLES, odom)


def _saved(tmp_path, scans: int = 45):
    slam = Slam(CFG)
    _feed(slam, range(scans))
    path = tmp_path / "lab.session"
    save_session(path, slam, CFG, newest_scan_ns=_scan(scans - 1)[0])
    return slam, path


def test_resumed_session_maps_on_exactly_as_the_uninterrupted_one(tmp_path):
    whole = Slam(CFG)
    _feed(whole, range(70))
    whole.optimize()

    first, path = _saved(tmp_path)
    stats = first.stats()
    assert stats.submaps > 2 and stats.loop_closures > 0 and stats.optimizations > 0
    session = load_session(path, CFG)
    assert session.newest_scan_ns == _scan(44)[0]
    resumed = session.slam
    assert resumed.stats() == stats
    np.testing.assert_array_equal(resumed.grid().cells, first.grid().cells)
    _feed(resumed, range(45, 70))
    resumed.optimize()

    assert resumed.stats() == whole.stats()
    a, b = resumed.poses(), whole.poses()
    np.testing.assert_array_equal(a.stamps_ns, b.stamps_ns)
    np.testing.assert_allclose(a.xyyaw, b.xyyaw, atol=1e-9)
    np.testing.assert_array_equal(resumed.grid().cells, whole.grid().cells)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_a_map_rendered_as_it_grows_equals_one_rendered_afresh():
    """Finished submaps' splats are kept between renders: kept ones must be
    dropped when an optimisation moves their anchors."""
    live = Slam(CFG)
    for k in range(0, 70, 5):
        _feed(live, range(k, k + 5))
        live.grid()  # a node publishing the map as it goes
    live.optimize()
    stats = live.stats()
    assert stats.submaps > 4 and stats.optimizations > 1
    afresh = Slam.restore(CFG, live.state())
    np.testing.assert_array_equal(live.grid().cells, afresh.grid().cells)


def test_an_empty_session_round_trips(tmp_path):
    path = tmp_path / "empty.session"
    save_session(path, Slam(CFG), CFG, newest_scan_ns=0)
    slam = load_session(path, CFG).slam
    assert slam.stats().scans == 0
    _feed(slam, range(3))
    assert slam.stats().scans == 3


def test_every_truncation_of_a_session_file_is_a_session_error(tmp_path):
    _, path = _saved(tmp_path, scans=8)
    data = path.read_bytes()
    for n in sorted({0, 7, 8, 20, 51, 52, 53, len(data) // 2, len(data) - 1}):
        with pytest.raises(SessionError, match="truncated"):
            decode_session(data[:n], "cut")


def test_a_flipped_byte_anywhere_in_the_payload_is_a_checksum_error(tmp_path):
    _, path = _saved(tmp_path, scans=8)
    data = bytearray(path.read_bytes())
    rng = np.random.default_rng(0)
    for i in rng.integers(52, len(data), 20).tolist():
        damaged = bytearray(data)
        damaged[i] ^= 0x10
        with pytest.raises(SessionError, match="checksum"):
            decode_session(bytes(damaged), "flip")


def test_wrong_magic_version_and_garbage_are_named(tmp_path):
    _, path = _saved(tmp_path, scans=8)
    data = path.read_bytes()
    with pytest.raises(SessionError, match="magic"):
        decode_session(b"P5\n" + data[3:], "pgm")
    newer = data[:8] + struct.pack("<I", FORMAT_VERSION + 1) + data[12:]
    with pytest.raises(SessionError, match=f"version {FORMAT_VERSION}, got"):
        decode_session(newer, "newer")
    # A well-formed header and checksum over a payload that is not a session.
    junk = b"not zlib"
    forged = (
        struct.pack("<8sIQ32s", MAGIC, FORMAT_VERSION, len(junk), b"")[:20]
        + hashlib.sha256(junk).digest()
        + junk
    )
    with pytest.raises(SessionError, match="does not decode"):
        decode_session(forged, "forged")


def test_a_session_made_with_another_config_names_the_differing_fields(tmp_path):
    _, path = _saved(tmp_path, scans=8)
    other = msgspec.structs.replace(
        CFG,
        map_resolution=0.025,
        loop_closure=msgspec.structs.replace(CFG.loop_closure, min_score=0.7),
    )
    with pytest.raises(SessionError) as err:
        load_session(path, other)
    assert "slam.map_resolution" in str(err.value)
    assert "slam.loop_closure.min_score" in str(err.value)


def test_a_session_resumes_under_other_node_settings(tmp_path):
    """How the node feeds and publishes the map is not what the map is."""
    first, path = _saved(tmp_path, scans=8)
    node_side = msgspec.structs.replace(
        CFG, map_pub_period=10.0, deskew=False, odometry_wait_s=0.1, max_scan_lag_s=2.0
    )
    resumed = load_session(path, node_side).slam
    assert resumed.stats() == first.stats()


def _forge(payload: bytes) -> bytes:
    """A file with a valid header and checksum around ``payload`` (msgpack)."""
    body = zlib.compress(payload)
    head = struct.pack("<8sIQ", MAGIC, FORMAT_VERSION, len(body))
    return head + hashlib.sha256(body).digest() + body


def test_a_checksummed_payload_with_parts_that_do_not_fit_is_a_session_error(
    tmp_path,
):
    """A writer bug (not corruption: the checksum holds) must still be a clear
    error: arrays of the wrong shape, an unknown extension, wrong lengths."""
    _, path = _saved(tmp_path, scans=8)
    raw = msgspec.msgpack.Decoder(ext_hook=msgspec.msgpack.Ext).decode(
        zlib.decompress(path.read_bytes()[52:])
    )

    def array(dtype: str, shape: list[int], data: bytes) -> msgspec.msgpack.Ext:
        return msgspec.msgpack.Ext(1, msgspec.msgpack.encode([dtype, shape, data]))

    cases = {
        "an array does not decode": ("pose", array("<f8", [5], bytes(24))),
        "expected an array of": ("pose", array("|O", [1], bytes(8))),
        "expected array extension 1": ("pose", msgspec.msgpack.Ext(7, b"")),
        "pose of shape": ("pose", array("<f8", [2], bytes(16))),
        "anchor of shape": ("anchor", array("<i8", [3], bytes(24))),
        "expected ndarray, got list": ("pose", [0.0, 0.0, 0.0]),
    }
    for message, (field, value) in cases.items():
        forged = dict(raw, state=dict(raw["state"], **{field: value}))
        data = _forge(msgspec.msgpack.encode(forged))
        (tmp_path / "forged").write_bytes(data)
        with pytest.raises(SessionError, match=message):
            load_session(tmp_path / "forged", CFG)
