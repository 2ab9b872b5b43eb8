"""ctypes wrapper of libmecanav_fw.so: the Due firmware core, stepped by the caller.

Self-contained (ctypes + stdlib) so a simulator can run the exact firmware in
lock-step: feed it host bytes, step it with time, encoder counts and (optionally)
a DMP FIFO packet, apply the PWM it returns, and read the bytes it sends::

    with HostFirmware() as fw:
        fw.feed_rx(frame_bytes)
        pwm = fw.step(now_us, counts)
        out = fw.take_tx()

The library is built by ``make -C firmware lib`` (``firmware/build/``);
``MECANAV_FW_LIB`` overrides the path.
"""

from __future__ import annotations

import ctypes
import math
import os
import struct
from collections.abc import Sequence
from pathlib import Path

ABI_VERSION = 1
DMP_PACKET_BYTES = 42
DEFAULT_LIBRARY = (
    Path(__file__).resolve().parent.parent / "firmware" / "build" / "libmecanav_fw.so"
)


class LibraryNotBuilt(FileNotFoundError):
    """The shared library is not where it was looked for."""


def library_path() -> Path:
    """Where the library is expected: ``$MECANAV_FW_LIB`` or ``firmware/build``."""
    env = os.environ.get("MECANAV_FW_LIB")
    return Path(env) if env else DEFAULT_LIBRARY


def _load(path: Path) -> ctypes.CDLL:
    if not path.exists():
        raise LibraryNotBuilt(
            f"expected the firmware host library at {path}; run `make -C firmware lib`"
        )
    lib = ctypes.CDLL(str(path))
    lib.fw_abi_version.restype = ctypes.c_uint32
    lib.fw_abi_version.argtypes = []
    if lib.fw_abi_version() != ABI_VERSION:
        raise OSError(
            f"{path} has ABI {lib.fw_abi_version()}, this wrapper expects {ABI_VERSION}"
        )
    lib.fw_create.restype = ctypes.c_void_p
    lib.fw_create.argtypes = []
    lib.fw_destroy.restype = None
    lib.fw_destroy.argtypes = [ctypes.c_void_p]
    lib.fw_set_dmp_status.restype = None
    lib.fw_set_dmp_status.argtypes = [ctypes.c_void_p, ctypes.c_uint8]
    lib.fw_step.restype = None
    lib.fw_step.argtypes = [
        ctypes.c_void_p,
        ctypes.c_uint32,
        ctypes.POINTER(ctypes.c_int32),
        ctypes.c_char_p,
        ctypes.POINTER(ctypes.c_int16),
    ]
    lib.fw_feed_rx.restype = None
    lib.fw_feed_rx.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_size_t]
    lib.fw_take_tx.restype = ctypes.c_size_t
    lib.fw_take_tx.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_size_t]
    lib.fw_flags.restype = ctypes.c_uint16
    lib.fw_flags.argtypes = [ctypes.c_void_p]
    return lib


class HostFirmware:
    """One firmware instance (its own PIDs, watchdog, link buffers)."""

    def __init__(self, path: Path | None = None) -> None:
        self._lib = _load(path or library_path())
        handle = self._lib.fw_create()
        if not handle:
            raise MemoryError("fw_create returned NULL")
        self._h = ctypes.c_void_p(handle)
        self._counts = (ctypes.c_int32 * 4)()
        self._pwm = (ctypes.c_int16 * 4)()
        self._tx = ctypes.create_string_buffer(4096)

    def close(self) -> None:
        """Free the firmware; the object is unusable afterwards."""
        if self._h:
            self._lib.fw_destroy(self._h)
            self._h = ctypes.c_void_p()

    def __enter__(self) -> HostFirmware:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def set_dmp_status(self, status: int) -> None:
        """i2cdevlib ``dmpInitialize()`` result: 0 ok, 1 memory load, 2 config."""
        self._lib.fw_set_dmp_status(self._h, status)

    def step(
        self, now_us: int, counts: Sequence[int], dmp_packet: bytes | None = None
    ) -> list[int]:
        """One main-loop pass; returns the PWM per wheel (FL, FR, RL, RR), −255..255.

        ``now_us`` wraps at 2³²; ``counts`` are cumulative int32 encoder counts;
        ``dmp_packet`` is a fresh 42-byte DMP FIFO packet (see :func:`dmp_packet`).
        """
        if dmp_packet is not None and len(dmp_packet) != DMP_PACKET_BYTES:
            raise ValueError(
                f"expected a {DMP_PACKET_BYTES}-byte DMP packet, got {len(dmp_packet)}"
            )
        for i in range(4):
            self._counts[i] = counts[i]
        self._lib.fw_step(
            self._h, now_us & 0xFFFFFFFF, self._counts, dmp_packet, self._pwm
        )
        return list(self._pwm)

    def feed_rx(self, data: bytes) -> None:
        """Bytes from the host (the driver's serial writes)."""
        self._lib.fw_feed_rx(self._h, data, len(data))

    def take_tx(self) -> bytes:
        """Everything the firmware has queued for the host since the last call."""
        out = bytearray()
        while True:
            n = self._lib.fw_take_tx(self._h, self._tx, len(self._tx))
            if n == 0:
                return bytes(out)
            out += self._tx.raw[:n]

    @property
    def flags(self) -> int:
        """Flags of the latest telemetry (PROTOCOL.md)."""
        return self._lib.fw_flags(self._h)


def dmp_packet(
    quat_wxyz: Sequence[float],
    gyro_rad_s: Sequence[float],
    accel_mps2: Sequence[float],
    gyro_lsb_per_dps: float = 16.4,
    accel_lsb_per_g: float = 8192.0,
) -> bytes:
    """A MotionApps 2.0 FIFO packet for a simulated MPU6050, as the DMP would send.

    Fields are big-endian int32 with the value in the high int16 (docs/devices.md):
    quaternion × 16384, gyro in LSB (°/s × 16.4), accel in LSB (g × 8192).
    """

    def i16(v: float) -> int:
        return max(-32768, min(32767, round(v)))

    words = [i16(q * 16384.0) for q in quat_wxyz]
    words += [i16(math.degrees(g) * gyro_lsb_per_dps) for g in gyro_rad_s]
    words += [i16(a / 9.80665 * accel_lsb_per_g) for a in accel_mps2]
    return b"".join(struct.pack(">hH", w, 0) for w in words) + b"\x00\x00"
