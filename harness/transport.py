"""``mecanav bench transport``: codec speed, and latency and throughput between
two processes over Zenoh on loopback.

Run as ``python -m harness.transport PORT latency|throughput COUNT`` it
is the publishing peer that ``run`` starts.
"""

from __future__ import annotations

import os
import socket
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from mecanav.benchmark import Metric, Progress
from mecanav.runtime import Node, ZenohSettings
from mecanav.runtime.codec import decoder, encode
from schemas import LaserScan, OccupancyGrid, TwistStamped

LATENCY_COUNT = 500
THROUGHPUT_COUNT = 200_000


def _median_us(action, repeats: int, batch: int) -> float:
    samples = []
    for _ in range(repeats):
        start = time.perf_counter_ns()
        for _ in range(batch):
            action()
        samples.append((time.perf_counter_ns() - start) / batch / 1e3)
    return statistics.median(samples)


def codec_metrics(progress: Progress) -> dict[str, Metric]:
    rng = np.random.default_rng(0)
    scan = LaserScan.from_arrays(
        rng.uniform(0.13, 8.0, 360),
        rng.uniform(0, 255, 360),
        stamp_ns=1,
        frame_id="laser",
        angle_increment=float(np.deg2rad(1.0)),
    )
    scan_decoder = decoder(LaserScan)
    progress("scan codec: 360-beam LaserScan encode+decode")
    scan_us = _median_us(lambda: scan_decoder.decode(encode(scan)), 21, 2000)
    grid = OccupancyGrid.from_array(
        rng.integers(-1, 101, (2048, 2048), dtype=np.int8), frame_id="map"
    )
    grid_decoder = decoder(OccupancyGrid)
    progress("grid codec: 2048 x 2048 OccupancyGrid encode+decode")
    grid_ms = _median_us(lambda: grid_decoder.decode(encode(grid)).cells_array, 21, 5)
    return {
        "scan_codec_us_median": Metric(
            value=scan_us, unit="us", target=10, better="lower"
        ),
        "grid_codec_ms_median": Metric(
            value=grid_ms / 1e3, unit="ms", target=20, better="lower"
        ),
    }


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _settings(listen: int | None = None, connect: int | None = None) -> ZenohSettings:
    return ZenohSettings(
        listen=[f"tcp/127.0.0.1:{listen}"] if listen else [],
        connect=[f"tcp/127.0.0.1:{connect}"] if connect else [],
        multicast_scouting=False,
    )


class _Arrivals:
    """Receive times and send stamps of the messages that arrived, ns."""

    def __init__(self) -> None:
        self.received_ns: list[int] = []
        self.sent_ns: list[int] = []
        self.lock = threading.Lock()

    def add(self, message: TwistStamped) -> None:
        now = time.time_ns()
        with self.lock:
            self.received_ns.append(now)
            self.sent_ns.append(message.stamp_ns)


def _run_peer(mode: str, count: int, port: int) -> _Arrivals:
    """Start the publishing peer and record what arrives until it goes quiet."""
    arrivals = _Arrivals()
    with Node("bench_sub", _settings(listen=port)) as node:
        node.subscribe(node.keys.cmd_vel, arrivals.add)
        repo = Path(__file__).resolve().parent.parent
        peer = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "harness.transport",
                str(port),
                mode,
                str(count),
            ],
            env={**os.environ, "PYTHONPATH": str(repo)},
        )
        try:
            quiet_since = time.monotonic()
            seen = 0
            while time.monotonic() - quiet_since < 3.0 and seen < count:
                time.sleep(0.1)
                if len(arrivals.received_ns) != seen:
                    seen = len(arrivals.received_ns)
                    quiet_since = time.monotonic()
        finally:
            peer.kill()
            peer.wait()
    return arrivals


def link_metrics(progress: Progress) -> dict[str, Metric]:
    progress(f"latency: {LATENCY_COUNT} messages at 100 Hz between two processes")
    latency = _run_peer("latency", LATENCY_COUNT, _free_port())
    delays_ms = (np.array(latency.received_ns) - np.array(latency.sent_ns)) / 1e6
    progress(f"throughput: {THROUGHPUT_COUNT} small messages, as fast as possible")
    burst = _run_peer("throughput", THROUGHPUT_COUNT, _free_port())
    span_s = (burst.received_ns[-1] - burst.received_ns[0]) / 1e9
    return {
        "latency_p50_ms": Metric(value=float(np.percentile(delays_ms, 50)), unit="ms"),
        "latency_p99_ms": Metric(
            value=float(np.percentile(delays_ms, 99)),
            unit="ms",
            target=1,
            better="lower",
        ),
        "latency_lost": Metric(value=LATENCY_COUNT - len(delays_ms), unit="msgs"),
        "throughput_msgs_per_s": Metric(
            value=(len(burst.received_ns) - 1) / span_s,
            unit="1/s",
            target=20_000,
            better="higher",
        ),
        "throughput_delivered_fraction": Metric(
            value=len(burst.received_ns) / THROUGHPUT_COUNT, unit="-"
        ),
    }


def run(progress: Progress) -> dict[str, Metric]:
    return {**codec_metrics(progress), **link_metrics(progress)}


def _publish(port: int, mode: str, count: int) -> None:
    """The peer's side: publish ``count`` TwistStamped stamped with their send time."""
    with Node("bench_pub", _settings(connect=port)) as node:
        publisher = node.publisher(node.keys.cmd_vel)
        node.wait(1.0)  # discovery
        period_ns = 10_000_000 if mode == "latency" else 0
        next_ns = time.time_ns()
        for _ in range(count):
            if period_ns:
                next_ns += period_ns
                while time.time_ns() < next_ns:
                    time.sleep(max(0.0, (next_ns - time.time_ns()) / 1e9 - 0.0005))
            publisher.put(TwistStamped(stamp_ns=time.time_ns()))
        node.wait(2.0)


if __name__ == "__main__":
    _publish(int(sys.argv[1]), sys.argv[2], int(sys.argv[3]))
