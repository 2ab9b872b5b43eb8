"""``mecanav record`` and ``mecanav play``: the robot's messages in MCAP files.

Each message is stored twice, on two channels of the same key:

- ``json``: the message as JSON, with its JSON Schema (``msgspec.json.schema``),
  so Foxglove Studio and other MCAP tools can open the file;
- ``mecanav-msgpack``: the payload exactly as it travelled, so ``play`` puts
  the same bytes back on the same key, with the recorded timing.

Log times are the receive times (ns since the epoch); publish times are the
messages' own stamps where they have one.

Offline tools (``mecanav slam replay``, tests) read a recording with
``read_messages`` (decoded messages, optionally of some keys only) or
``read_recording`` (the raw payloads).

Errors::

    RecordingError   not an MCAP file, not one of ``record``'s, or a payload
                     that is not a mecanav message
"""

from __future__ import annotations

import logging
import os
import queue
import struct
import time
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import msgspec
import zenoh
import zenoh.ext
import zstandard
from mcap import records as mcap_records
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.stream_reader import StreamReader
from mcap.writer import Writer

from mecanav.runtime import Node
from mecanav.runtime.codec import any_decoder
from schemas import KeyNameError, Keys, Message, Stamped

log = logging.getLogger(__name__)

RAW_ENCODING = "mecanav-msgpack"
JSON_ENCODING = "json"


class RecordingError(ValueError):
    """An MCAP file that cannot be read back, and why."""


# What the mcap reader raises on a damaged file: its own errors, and those of
# struct, the index lookups and the chunk decompressors, let through as they are.
_DAMAGED = (
    McapError,
    struct.error,
    EOFError,
    OSError,  # seeking to an offset a damaged footer names
    ValueError,
    KeyError,
    OverflowError,  # a chunk claiming more uncompressed bytes than ssize_t
    IndexError,
    zstandard.ZstdError,
    RuntimeError,  # lz4.frame's decompression errors
    MemoryError,  # a chunk whose damaged size field names more than this machine has
)


def _not_mcap(path: Path, err: Exception) -> RecordingError:
    return RecordingError(
        f"{path}: expected an MCAP file: {str(err) or type(err).__name__}"
    )


class _Bounded:
    """A file whose reads never ask for more than is left in it.

    No record is longer than the file, but a damaged length field (of a
    record or a chunk's data) would make the mcap reader allocate what it
    names, up to exabytes, before reading a byte.
    """

    def __init__(self, file, size: int) -> None:
        self._file = file
        self._size = size

    def read(self, n: int = -1) -> bytes:
        left = max(0, self._size - self._file.tell())
        return self._file.read(left if n is None or n < 0 else min(n, left))

    def __getattr__(self, name: str):
        return getattr(self._file, name)


@dataclass(frozen=True)
class Recorded:
    """One raw message of a recording: its key, receive time and payload."""

    key: str
    log_time_ns: int
    data: bytes


def _matches(key: str, names: set[str]) -> bool:
    """``key`` (``robot/scan``) is one of ``names``, given whole or without
    the robot's name (``scan``, ``tf/odom/base_link``)."""
    return key in names or key.split("/", 1)[-1] in names


def read_recording(path: Path, keys: Iterable[str] | None = None) -> Iterator[Recorded]:
    """The raw messages of an MCAP file made by ``record``, in log-time order;
    with ``keys``, only those on these keys (whole, ``robot/scan``, or
    without the robot's name, ``scan``).

    A recording whose writer was killed has no summary or footer: it is read
    front to back up to its last complete chunk instead. Raises
    ``RecordingError`` (a ``ValueError``) for a file that is not a readable
    MCAP, and ``OSError`` when it cannot be opened.
    """
    names = None if keys is None else set(keys)
    with open(path, "rb") as file:
        size = os.fstat(file.fileno()).st_size
        stream = _Bounded(file, size)
        try:
            complete = (
                SeekingReader(stream, record_size_limit=size).get_summary() is not None
            )
        except _DAMAGED:
            complete = False
        file.seek(0)
        read = _read_complete if complete else _read_truncated
        for item in read(stream, size, path):
            if names is None or _matches(item.key, names):
                yield item


def _read_complete(stream, size: int, path: Path) -> Iterator[Recorded]:
    try:
        reader = SeekingReader(stream, record_size_limit=size)
        for _schema, channel, message in reader.iter_messages(log_time_order=True):
            if channel.message_encoding == RAW_ENCODING:
                yield Recorded(channel.topic, message.log_time, message.data)
    except _DAMAGED as err:
        raise _not_mcap(path, err) from err


def _read_truncated(stream, size: int, path: Path) -> Iterator[Recorded]:
    """Every message of the complete chunks of a recording cut short."""
    channels: dict[int, mcap_records.Channel] = {}
    items: list[Recorded] = []
    try:
        for record in StreamReader(stream, record_size_limit=size).records:
            if isinstance(record, mcap_records.Channel):
                channels[record.id] = record
            elif (
                isinstance(record, mcap_records.Message)
                and record.channel_id in channels
            ):
                channel = channels[record.channel_id]
                if channel.message_encoding == RAW_ENCODING:
                    items.append(Recorded(channel.topic, record.log_time, record.data))
    except _DAMAGED as err:
        if not channels:
            raise _not_mcap(path, err) from err
        log.warning(
            "%s ends early (%s): read %d messages up to its last complete chunk",
            path,
            err,
            len(items),
        )
    items.sort(key=lambda item: item.log_time_ns)
    yield from items


@dataclass(frozen=True)
class RecordedMessage:
    """One decoded message of a recording.

    ``log_time_ns`` is when the recorder received it (ns since the epoch);
    the message's own time, if it has one, is ``message.stamp_ns``.
    """

    key: str
    log_time_ns: int
    message: Message


def read_messages(
    path: Path, keys: Iterable[str] | None = None
) -> Iterator[RecordedMessage]:
    """Each message of a recording decoded, in log-time order, for offline
    replays such as ``mecanav slam replay``::

        for item in read_messages(path, keys=["scan", "odom"]):
            match item.message:
                case LaserScan() as scan: ...

    ``keys`` as in ``read_recording``. A payload that is not a mecanav
    message raises ``RecordingError`` (``record`` keeps such payloads raw).
    """
    decode = any_decoder().decode
    for item in read_recording(path, keys):
        try:
            message = decode(item.data)
        except (msgspec.DecodeError, msgspec.ValidationError) as err:
            raise RecordingError(
                f"{path}: the message on {item.key} logged at {item.log_time_ns} ns "
                f"is not a mecanav message: {err}"
            ) from err
        yield RecordedMessage(item.key, item.log_time_ns, message)


class _Channels:
    """The MCAP schemas and channels of one file, registered as keys appear."""

    def __init__(self, writer: Writer) -> None:
        self._writer = writer
        self._schemas: dict[type, int] = {}
        self._raw: dict[str, int] = {}
        self._json: dict[tuple[str, type], int] = {}

    def raw(self, key: str) -> int:
        if key not in self._raw:
            self._raw[key] = self._writer.register_channel(
                topic=key, message_encoding=RAW_ENCODING, schema_id=0
            )
        return self._raw[key]

    def json(self, key: str, message_type: type) -> int:
        if (key, message_type) not in self._json:
            if message_type not in self._schemas:
                self._schemas[message_type] = self._writer.register_schema(
                    name=message_type.__name__,
                    encoding="jsonschema",
                    data=msgspec.json.encode(msgspec.json.schema(message_type)),
                )
            self._json[key, message_type] = self._writer.register_channel(
                topic=key,
                message_encoding=JSON_ENCODING,
                schema_id=self._schemas[message_type],
            )
        return self._json[key, message_type]


class _Flushing:
    """A file whose every write reaches the OS at once: the MCAP writer
    writes whole records (a chunk at a time), so a killed recorder leaves
    every finished chunk on disk.
    """

    def __init__(self, stream) -> None:
        self._stream = stream

    def write(self, data) -> int:
        written = self._stream.write(data)
        self._stream.flush()
        return written

    def tell(self) -> int:
        return self._stream.tell()


def record(
    node: Node,
    path: Path,
    names: list[str],
    duration_s: float | None = None,
    chunk_bytes: int = 256 * 1024,
) -> int:
    """Record every message on ``names`` (default ``<robot>/**``) until
    SIGINT/SIGTERM or ``duration_s``.

    Each chunk of ``chunk_bytes`` goes to the file as it fills (flushed),
    so a recorder killed outright loses at most its unfinished chunk.
    """
    exprs = [_expr(node, name) for name in names] or [f"{node.keys.robot}/**"]
    arrivals: queue.Queue[Recorded] = queue.Queue()

    def on_sample(sample: zenoh.Sample) -> None:
        # Only enqueue here: encoding and writing happen on the main thread.
        arrivals.put(
            Recorded(str(sample.key_expr), time.time_ns(), sample.payload.to_bytes())
        )

    for expr in exprs:
        # Advanced subscribers also fetch what latched publishers hold (the map).
        zenoh.ext.declare_advanced_subscriber(
            node.session,
            expr,
            on_sample,
            history=zenoh.ext.HistoryConfig(detect_late_publishers=True),
        )
    log.info("recording %s to %s (Ctrl-C stops)", ", ".join(exprs), path)
    deadline = None if duration_s is None else time.monotonic() + duration_s
    counts: Counter[str] = Counter()
    undecodable: set[str] = set()
    decode = any_decoder().decode
    with open(path, "wb") as stream:
        writer = Writer(_Flushing(stream), chunk_size=chunk_bytes)
        writer.start(profile="", library="mecanav")
        channels = _Channels(writer)
        while True:
            finished = node.stopping or (
                deadline is not None and time.monotonic() >= deadline
            )
            try:
                item = arrivals.get(timeout=0.0 if finished else 0.1)
            except queue.Empty:
                if finished:
                    break
                continue
            counts[item.key] += 1
            try:
                message = decode(item.data)
            except (msgspec.DecodeError, msgspec.ValidationError) as err:
                message = None
                if item.key not in undecodable:
                    undecodable.add(item.key)
                    log.warning(
                        "%s: not a mecanav message, kept raw (%s)", item.key, err
                    )
            publish_time_ns = item.log_time_ns
            if isinstance(message, Stamped) and message.stamp_ns > 0:
                publish_time_ns = message.stamp_ns
            writer.add_message(
                channels.raw(item.key),
                log_time=item.log_time_ns,
                data=item.data,
                publish_time=publish_time_ns,
                sequence=counts[item.key],
            )
            if message is not None:
                writer.add_message(
                    channels.json(item.key, type(message)),
                    log_time=item.log_time_ns,
                    data=msgspec.json.encode(message),
                    publish_time=publish_time_ns,
                    sequence=counts[item.key],
                )
        writer.finish()
    log.info(
        "recorded %d messages on %d keys to %s",
        sum(counts.values()),
        len(counts),
        path,
    )
    return 0


def play(node: Node, path: Path, speed: float = 1.0, loop: bool = False) -> int:
    """Publish a recording's raw payloads on their keys with the recorded
    timing divided by ``speed``; again from the start with ``loop``.
    """
    try:
        items = list(read_recording(path))
    except (OSError, RecordingError) as err:
        log.error("%s: cannot read the recording: %s", path, err)
        return 2
    if not items:
        log.error(
            "%s holds no %s channels: was it made by mecanav record?",
            path,
            RAW_ENCODING,
        )
        return 2
    publishers = {key: _publisher(node, key) for key in {i.key for i in items}}
    node.wait(0.5)  # let subscribers discover the new publishers
    first_ns = items[0].log_time_ns
    log.info(
        "playing %d messages (%.1f s) from %s at ×%g",
        len(items),
        (items[-1].log_time_ns - first_ns) / 1e9,
        path,
        speed,
    )
    while True:
        start_s = time.monotonic()
        for item in items:
            delay_s = start_s + (item.log_time_ns - first_ns) / 1e9 / speed
            if node.wait(max(0.0, delay_s - time.monotonic())):
                return 0
            publishers[item.key].put(item.data)
        if not loop:
            break
    node.wait(0.2)  # let the last messages leave before the session closes
    return 0


def _publisher(node: Node, key: str):
    """A raw publisher for ``key``; latched keys keep their last sample."""
    robot = key.split("/", 1)[0]
    try:
        latched = Keys(robot).resolve(key).latched
    except KeyNameError:
        latched = False
    if latched:
        return zenoh.ext.declare_advanced_publisher(
            node.session,
            key,
            cache=zenoh.ext.CacheConfig(max_samples=1),
            publisher_detection=True,
        )
    return node.session.declare_publisher(key)


def _expr(node: Node, name: str) -> str:
    """A topic's key (``scan``, ``tf/odom/base_link``) or a key expression."""
    try:
        return node.keys.resolve(name).expr
    except KeyNameError:
        if "*" not in name and "/" not in name:
            raise
        return name
