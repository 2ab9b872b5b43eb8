"""Recordings survive their recorder's end: SIGTERM closes the file cleanly,
SIGKILL leaves it readable up to its last complete chunk.

A real ``mecanav record`` child records scans that the test publishes over
loopback Zenoh; the file is then read with ``read_recording``.
"""

from __future__ import annotations

import signal
import subprocess
import sys

import numpy as np
import pytest
from mcap.exceptions import McapError
from mcap.reader import make_reader

from mecanav.runtime import Node
from mecanav.runtime.codec import encode
from mecanav.tools.record import read_recording
from schemas import LaserScan
from tests.conftest import REPO, free_port, loopback, wait_matched

pytestmark = [pytest.mark.slow, pytest.mark.timeout(60)]

SCANS = 200
BEAMS = 1000  # 4 kB raw + ~6 kB JSON: a 256 kB chunk holds about 25 scans


def _wait_for_subscriber(node: Node, recorder: subprocess.Popen) -> None:
    """Until the recorder's subscription on ``scan`` reaches the test's node."""

    def alive() -> None:
        assert recorder.poll() is None, "the recorder died"

    wait_matched(
        node.session,
        node.keys.scan.expr,
        "the recorder to subscribe to scan",
        check=alive,
    )


def _record(tmp_path, stop: signal.Signals):
    """Record SCANS scans, stop the recorder with ``stop``; the file, what was
    sent (in order) and the recorder's exit code."""
    path = tmp_path / "session.mcap"
    port = free_port()
    with Node("source", loopback(listen_port=port)) as node:
        recorder = subprocess.Popen(
            [
                sys.executable, "-m", "mecanav", "record", str(path), "scan",
                "--no-multicast", "--connect", f"tcp/127.0.0.1:{port}",
            ],
            cwd=REPO,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )  # fmt: skip
        try:
            _wait_for_subscriber(node, recorder)
            sent = []
            for i in range(SCANS):
                scan = LaserScan.from_arrays(
                    np.full(BEAMS, 1.0 + i / 100, np.float32),
                    stamp_ns=1_000_000_000 + i * 10_000_000,
                    frame_id="laser",
                    angle_increment=2 * np.pi / BEAMS,
                )
                node.publish(node.keys.scan, scan)
                sent.append(encode(scan))
                node.wait(0.005)
            # The recorder writes what it got: nothing to wait on, it holds
            # its unfinished chunk in memory (and logs nothing per message).
            node.wait(1.0)
            recorder.send_signal(stop)
            code = recorder.wait(timeout=15)
        finally:
            if recorder.poll() is None:
                recorder.kill()
                recorder.wait()
    return path, sent, code


def test_sigterm_closes_the_recording_with_its_summary_and_every_message(tmp_path):
    path, sent, code = _record(tmp_path, signal.SIGTERM)
    assert code == 0
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and len(summary.chunk_indexes) > 1
    assert [item.data for item in read_recording(path)] == sent


def test_sigkill_leaves_every_complete_chunk_readable(tmp_path):
    """Killed outright, the recorder never writes the footer; the messages of
    its complete chunks read back in order, byte for byte, and what is lost
    fits in the last (unfinished) chunk of 256 kB."""
    path, sent, code = _record(tmp_path, signal.SIGKILL)
    assert code == -signal.SIGKILL
    with open(path, "rb") as stream:
        with pytest.raises(McapError):
            make_reader(stream).get_summary()
    got = [item.data for item in read_recording(path)]
    assert got == sent[: len(got)]
    per_chunk = 256 * 1024 // (BEAMS * 4 + BEAMS * 16 // 3)
    assert len(got) >= SCANS - 2 * per_chunk, (len(got), per_chunk)
