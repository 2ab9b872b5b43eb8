"""SLAM session files: the whole mapping state on disk, verified on the way back.

A session file holds the pose graph, every submap's grid (which together are
the map), every scan's pose, the odometry state and the config the session
was made with, so mapping resumes exactly where it stopped. Layout::

    magic     8 bytes   b"MNVSLAM\\0"
    version   u32 LE    FORMAT_VERSION
    length    u64 LE    bytes of payload
    sha256    32 bytes  of payload
    payload             zlib-compressed msgpack of a SessionFile

Files are written whole or not at all (``mecanav.mapfile.write_atomic``). A
file that is truncated, corrupt, of another version or made with another
config is a ``SessionError`` naming the file and what is wrong.
"""

from __future__ import annotations

import hashlib
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

import msgspec
import numpy as np

from mecanav.mapfile import write_atomic
from services.slam.config import SlamConfig
from services.slam.core import Slam, SlamError, SlamState

MAGIC = b"MNVSLAM\0"
FORMAT_VERSION = 1
_HEADER = struct.Struct("<8sIQ32s")
_ARRAY_EXT = 1
_DTYPES = frozenset({"<f4", "<f8", "<i8", "|b1"})


class SessionError(ValueError):
    """A session file that cannot be read back: says which file and why."""


class SessionFile(msgspec.Struct, frozen=True, kw_only=True):
    """What a session file's payload decodes to."""

    config_json: bytes
    config_sha256: str
    newest_scan_ns: int
    state: SlamState


# How the node feeds and publishes the map, not what the map is made with: a
# session resumes under other values of these.
NODE_SETTINGS = frozenset(
    {
        "map_pub_period",
        "deskew",
        "odometry_wait_s",
        "scan_retry_s",
        "max_scan_lag_s",
        "files_dir",
    }
)


def _mapping_settings(config: dict) -> dict:
    return {k: v for k, v in config.items() if k not in NODE_SETTINGS}


def config_fingerprint(cfg: SlamConfig) -> str:
    """SHA-256 of the canonical JSON (fields in declaration order) of the
    config's mapping settings."""
    settings = _mapping_settings(msgspec.json.decode(msgspec.json.encode(cfg)))
    return hashlib.sha256(msgspec.json.encode(settings)).hexdigest()


def _enc_hook(obj: object) -> object:
    if isinstance(obj, np.ndarray):
        body = [obj.dtype.str, list(obj.shape), np.ascontiguousarray(obj).tobytes()]
        return msgspec.msgpack.Ext(_ARRAY_EXT, msgspec.msgpack.encode(body))
    raise TypeError(f"cannot store a {type(obj).__name__} in a session")


def _ext_hook(code: int, data: memoryview) -> np.ndarray:
    if code != _ARRAY_EXT:
        raise ValueError(f"expected array extension {_ARRAY_EXT}, got {code}")
    dtype, shape, raw = msgspec.msgpack.decode(data, type=tuple[str, list[int], bytes])
    if dtype not in _DTYPES:
        raise ValueError(f"expected an array of {sorted(_DTYPES)}, got {dtype!r}")
    return np.frombuffer(raw, dtype=np.dtype(dtype)).reshape(shape).copy()


def _dec_hook(kind: type, obj: object) -> object:
    """msgspec's dec_hook: a TypeError here becomes a ValidationError naming the
    field (other exceptions pass through msgspec untouched)."""
    if kind is np.ndarray and isinstance(obj, np.ndarray):
        return obj
    raise TypeError(f"expected {kind.__name__}, got {type(obj).__name__}")


_DECODER = msgspec.msgpack.Decoder(SessionFile, dec_hook=_dec_hook, ext_hook=_ext_hook)


def encode_session(slam: Slam, cfg: SlamConfig, newest_scan_ns: int) -> bytes:
    """The bytes of a session file of ``slam`` (made with ``cfg``)."""
    body = SessionFile(
        config_json=msgspec.json.encode(cfg),
        config_sha256=config_fingerprint(cfg),
        newest_scan_ns=int(newest_scan_ns),
        state=slam.state(),
    )
    payload = zlib.compress(msgspec.msgpack.encode(body, enc_hook=_enc_hook), 6)
    digest = hashlib.sha256(payload).digest()
    return _HEADER.pack(MAGIC, FORMAT_VERSION, len(payload), digest) + payload


def decode_session(data: bytes, where: str = "<bytes>") -> SessionFile:
    """Check the header, length and checksum, then decode; ``SessionError`` if
    anything does not hold."""
    if len(data) < _HEADER.size:
        raise SessionError(
            f"{where}: expected a session file of {_HEADER.size}+ bytes, got "
            f"{len(data)} (truncated?)"
        )
    magic, version, length, digest = _HEADER.unpack_from(data)
    if magic != MAGIC:
        raise SessionError(
            f"{where}: expected a SLAM session file (magic {MAGIC!r}), got {magic!r}"
        )
    if version != FORMAT_VERSION:
        raise SessionError(
            f"{where}: expected session format version {FORMAT_VERSION}, got {version}"
        )
    payload = data[_HEADER.size :]
    if len(payload) != length:
        raise SessionError(
            f"{where}: expected {length} bytes of payload, got {len(payload)} "
            "(truncated or appended to)"
        )
    if hashlib.sha256(payload).digest() != digest:
        raise SessionError(f"{where}: checksum mismatch, the file is corrupt")
    try:
        return _DECODER.decode(zlib.decompress(payload))
    except (zlib.error, msgspec.DecodeError, msgspec.ValidationError) as err:
        raise SessionError(f"{where}: the payload does not decode: {err}") from err
    except (ValueError, TypeError) as err:  # from the array extension
        raise SessionError(f"{where}: an array does not decode: {err}") from err


def save_session(path: Path, slam: Slam, cfg: SlamConfig, newest_scan_ns: int) -> int:
    """Write ``slam``'s session to ``path`` atomically; returns the bytes written."""
    data = encode_session(slam, cfg, newest_scan_ns)
    write_atomic(path, data)
    return len(data)


def _differences(saved: object, current: object, prefix: str = "") -> list[str]:
    if isinstance(saved, dict) and isinstance(current, dict):
        out = []
        for key in sorted(set(saved) | set(current)):
            out += _differences(saved.get(key), current.get(key), f"{prefix}{key}.")
        return out
    return [] if saved == current else [prefix.rstrip(".")]


def restore(session: SessionFile, cfg: SlamConfig, where: str) -> Slam:
    """The Slam of a decoded session; ``cfg`` must be the one it was made with."""
    if session.config_sha256 != config_fingerprint(cfg):
        # Files written before NODE_SETTINGS were left out of the hash.
        try:
            saved = msgspec.json.decode(session.config_json)
        except msgspec.DecodeError:
            saved = None
        current = msgspec.json.decode(msgspec.json.encode(cfg))
        fields = (
            _differences(_mapping_settings(saved), _mapping_settings(current))
            if isinstance(saved, dict)
            else ["(unreadable)"]
        )
        if fields:
            raise SessionError(
                f"{where}: made with another [slam] config; differs in "
                + ", ".join(f"slam.{f}" for f in fields[:6])
            )
    try:
        return Slam.restore(cfg, session.state)
    except (SlamError, ValueError, IndexError) as err:
        raise SessionError(f"{where}: {err}") from err


@dataclass(frozen=True, slots=True)
class Session:
    """A session read back: its Slam and the newest scan stamp it had mapped."""

    slam: Slam
    newest_scan_ns: int


def load_session(path: Path, cfg: SlamConfig) -> Session:
    """Read and verify ``path`` and rebuild its Slam (made with ``cfg``).

    Raises ``SessionError`` for a file that is truncated, corrupt, of another
    version or config; ``OSError`` passes through.
    """
    session = decode_session(Path(path).read_bytes(), str(path))
    return Session(restore(session, cfg, str(path)), session.newest_scan_ns)
