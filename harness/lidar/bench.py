"""``mecanav bench lidar``: Delta-2A decode + assembly rate, CPU at the real rate."""

from __future__ import annotations

import math
import statistics
import time

import numpy as np

from mecanav.benchmark import Metric, Progress
from services.lidar.build import assembler
from services.lidar.config import LidarConfig
from services.lidar.core import Delta2aDecoder, delta2a

SAMPLES_PER_FRAME = 47
REAL_RATE_SAMPLES_S = 5000.0
SPEED_REV_S = 6.5


def delta2a_stream(revolutions: int, rng: np.random.Generator) -> bytes:
    """Bytes of ``revolutions`` turns of 16 frames × 47 samples at 6.5 rev/s."""
    frames = []
    per_rev = delta2a.FRAMES_PER_REVOLUTION
    for k in range(revolutions * per_rev):
        ranges = rng.uniform(0.1, 9.0, SAMPLES_PER_FRAME)
        ranges[rng.random(SAMPLES_PER_FRAME) < 0.05] = np.inf
        frames.append(
            delta2a.encode_measurement(
                speed_rev_s=SPEED_REV_S,
                start_angle_rad=2 * math.pi * (k % per_rev) / per_rev,
                ranges_m=ranges,
                qualities=rng.integers(0, 256, SAMPLES_PER_FRAME),
            )
        )
    return b"".join(frames)


def _chunks(stream: bytes, size: int) -> list[bytes]:
    return [stream[i : i + size] for i in range(0, len(stream), size)]


def _decode_and_assemble(chunks: list[bytes], cfg: LidarConfig) -> int:
    decoder = Delta2aDecoder()
    scans = assembler(cfg)
    samples = 0
    for i, chunk in enumerate(chunks):
        for block in delta2a.to_blocks(decoder.feed(chunk, i)):
            samples += len(block)
            scans.push(block)
    return samples


def samples_per_s(
    cfg: LidarConfig, *, revolutions: int = 60, repeats: int = 7
) -> float:
    """Median decode + assembly rate over repeats, 256-byte reads, one core."""
    chunks = _chunks(delta2a_stream(revolutions, np.random.default_rng(0)), 256)
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        samples = _decode_and_assemble(chunks, cfg)
        rates.append(samples / (time.perf_counter() - start))
    return statistics.median(rates)


def cpu_percent_at_real_rate(cfg: LidarConfig, *, duration_s: float = 3.0) -> float:
    """Process CPU time per wall time while feeding 5000 samples/s paced in real time.

    Bytes are handed over once per ``cfg.read_timeout_s``, as the node's serial
    reads return them.
    """
    read_period_s = cfg.read_timeout_s
    frame_bytes = 13 + 3 * SAMPLES_PER_FRAME + 2
    bytes_per_s = REAL_RATE_SAMPLES_S / SAMPLES_PER_FRAME * frame_bytes
    revolutions = math.ceil(duration_s * REAL_RATE_SAMPLES_S / (16 * 47)) + 1
    stream = delta2a_stream(revolutions, np.random.default_rng(1))
    decoder = Delta2aDecoder()
    scans = assembler(cfg)
    sent = 0
    wall0 = time.perf_counter()
    cpu0 = time.process_time()
    next_read = wall0
    while (now := time.perf_counter()) - wall0 < duration_s:
        due = min(len(stream), int((now - wall0) * bytes_per_s))
        for block in delta2a.to_blocks(decoder.feed(stream[sent:due], int(now * 1e9))):
            scans.push(block)
        sent = due
        next_read += read_period_s
        time.sleep(max(0.0, next_read - time.perf_counter()))
    cpu_s = time.process_time() - cpu0
    return 100.0 * cpu_s / (time.perf_counter() - wall0)


def run(progress: Progress) -> dict[str, Metric]:
    cfg = LidarConfig()
    progress("lidar: decode + assembly throughput (Delta-2A, 7 repeats)")
    rate = samples_per_s(cfg)
    progress(f"lidar: {rate:.0f} samples/s; CPU at 5000 samples/s for 3 s")
    cpu = cpu_percent_at_real_rate(cfg)
    progress(f"lidar: {cpu:.2f} % of a core")
    return {
        "samples_per_s": Metric(
            value=rate, unit="1/s", target=100_000, better="higher"
        ),
        "cpu_percent_at_real_rate": Metric(
            value=cpu, unit="% of a core", target=3, better="lower"
        ),
    }
