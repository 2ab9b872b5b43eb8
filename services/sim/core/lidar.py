"""The Delta-2A lidar: timing of a spinning head, its noise model, and its wire frames.

Wire format per ``docs/devices.md``: 16 ``0xAD`` frames per turn, each
``AA, L(u16), version, 0x61, 0xAD, P(u16), speed(u8 × 0.05 rev/s),
offset(s16 × 0.01°), start(u16 × 0.01°), N × [quality u8, distance u16 ×
0.25 mm]``, then the 16-bit wrapping sum of the L bytes before it. Sample i
of a frame lies at ``start + i · 360° / (16 N)``; every sample is measured
at its own time, so a turning robot smears a turn exactly as the real head does.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..config import SimLidarConfig
from .raycast import Hits

FRAMES_PER_TURN = 16
HEADER = 0xAA
FRAME_TYPE = 0x61
CMD_MEASUREMENT = 0xAD
SPEED_UNIT_REV_S = 0.05
DISTANCE_UNIT_M = 0.00025
ANGLE_UNIT_DEG = 0.01


@dataclass(frozen=True, slots=True)
class FrameSchedule:
    """When and where the samples of the next frame are taken.

    ``t_ns`` (N,) int64 sample times; ``device_angle_rad`` (N,) head angles as
    the device counts them; ``beam_angle_rad`` (N,) the same in the laser frame
    (counter-clockwise, x forward); ``start_centideg`` the frame's start angle.
    """

    index: int
    t_ns: np.ndarray
    device_angle_rad: np.ndarray
    beam_angle_rad: np.ndarray
    start_centideg: int


@dataclass(frozen=True, slots=True)
class LidarFrame:
    """One emitted frame: stamp of its last sample, its samples, its bytes.

    ``range_m`` is NaN where the wire says 0 (no return).
    """

    stamp_ns: int
    start_centideg: int
    range_m: np.ndarray
    quality: np.ndarray
    data: bytes


def checksum(frame_without_sum: bytes) -> int:
    """The Delta-2A checksum: 16-bit wrapping sum of every byte before it."""
    return sum(frame_without_sum) & 0xFFFF


def encode_frame(
    *,
    start_centideg: int,
    speed_byte: int,
    quality: np.ndarray,
    distance_units: np.ndarray,
    protocol_version: int = 1,
    offset_centideg: int = 0,
) -> bytes:
    """A measurement (0xAD) frame with its checksum; distances in 0.25 mm units."""
    n = int(np.asarray(quality).shape[0])
    param_len = 5 + 3 * n
    length = 8 + param_len
    if length > 250:
        raise ValueError(f"frame length: expected <= 250, got {length} ({n} samples)")
    samples = np.empty((n, 3), dtype=np.uint8)
    dist = np.asarray(distance_units, dtype=np.uint16)
    samples[:, 0] = np.asarray(quality, dtype=np.uint8)
    samples[:, 1] = dist >> 8
    samples[:, 2] = dist & 0xFF
    body = (
        struct.pack(
            ">BHBBBHBhH",
            HEADER,
            length,
            protocol_version,
            FRAME_TYPE,
            CMD_MEASUREMENT,
            param_len,
            speed_byte,
            offset_centideg,
            start_centideg,
        )
        + samples.tobytes()
    )
    return body + struct.pack(">H", checksum(body))


class Delta2A:
    """The spinning head: which samples come next, and how a true range is read."""

    def __init__(self, cfg: SimLidarConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.rng = rng
        self.samples_per_turn = FRAMES_PER_TURN * cfg.samples_per_frame
        self.sample_period_s = 1.0 / (cfg.rotation_hz * self.samples_per_turn)
        self.speed_byte = min(255, round(cfg.rotation_hz / SPEED_UNIT_REV_S))
        self._cos_grazing = math.cos(cfg.grazing_angle_rad)
        n = cfg.samples_per_frame
        step_rad = 2.0 * math.pi / self.samples_per_turn
        # Head angles of each frame of a turn, fixed by the protocol's layout.
        self._device = [
            (k * n + np.arange(n)) * step_rad for k in range(FRAMES_PER_TURN)
        ]
        sign = -1.0 if cfg.clockwise else 1.0
        self._beam = [sign * d for d in self._device]
        for angles in (*self._device, *self._beam):
            angles.setflags(write=False)
        self._offsets = np.arange(n)

    def next_frame(self, index: int) -> FrameSchedule:
        """The samples of frame ``index`` (counted from power-on)."""
        n = self.cfg.samples_per_frame
        k = index % FRAMES_PER_TURN
        j = index * n + self._offsets
        t_ns = np.round(j * (self.sample_period_s * 1e9)).astype(np.int64)
        return FrameSchedule(
            index=index,
            t_ns=t_ns,
            device_angle_rad=self._device[k],
            beam_angle_rad=self._beam[k],
            start_centideg=k * 36000 // FRAMES_PER_TURN,
        )

    def measure(
        self, schedules: Sequence[FrameSchedule], hits: Hits
    ) -> list[LidarFrame]:
        """Turn the true hits of scheduled frames into the frames the device sends.

        ``hits`` holds the frames' samples back to back. Range noise σ =
        ``range_noise_m`` + ``range_noise_per_m`` · r; a sample drops out with
        ``dropout_probability``, or with ``grazing_dropout_probability`` when
        the beam meets the surface more than ``grazing_angle_rad`` off its
        normal; ranges outside [min, max] read 0.
        """
        cfg = self.cfg
        n = hits.range_m.shape[0]
        noise = self.rng.standard_normal(n)
        draw = self.rng.random(n)
        true_r = hits.range_m
        finite = np.isfinite(true_r)
        r0 = np.where(finite, true_r, 0.0)
        r = r0 + (cfg.range_noise_m + cfg.range_noise_per_m * r0) * noise
        p_drop = np.where(
            hits.cos_incidence < self._cos_grazing,
            cfg.grazing_dropout_probability,
            cfg.dropout_probability,
        )
        valid = finite & (r >= cfg.min_range_m) & (r <= cfg.max_range_m)
        valid &= draw >= p_drop
        units = np.where(valid, np.round(r / DISTANCE_UNIT_M), 0).astype(np.int64)
        units = np.clip(units, 0, 0xFFFF)
        valid &= units > 0
        quality = np.where(valid, cfg.quality, 0).astype(np.uint8)
        range_m = np.where(valid, units * DISTANCE_UNIT_M, np.nan)
        frames = []
        start = 0
        for schedule in schedules:
            stop = start + schedule.t_ns.shape[0]
            data = encode_frame(
                start_centideg=schedule.start_centideg,
                speed_byte=self.speed_byte,
                quality=quality[start:stop],
                distance_units=units[start:stop],
                protocol_version=cfg.protocol_version,
            )
            frames.append(
                LidarFrame(
                    stamp_ns=int(schedule.t_ns[-1]),
                    start_centideg=schedule.start_centideg,
                    range_m=range_m[start:stop],
                    quality=quality[start:stop],
                    data=data,
                )
            )
            start = stop
        return frames
