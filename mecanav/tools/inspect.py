"""``mecanav echo``, ``pub``, ``call`` and ``ls``: look at and poke a running robot."""

from __future__ import annotations

import logging
import queue
import sys
import time

import msgspec
import zenoh

from mecanav.runtime import Node, ServiceError
from mecanav.runtime.codec import any_decoder
from mecanav.tools.show import to_json_line
from mecanav.validation import decode_json_strict
from schemas import KeyNameError, Stamped

log = logging.getLogger(__name__)

# How long echo waits in silence before it checks that anyone is connected.
ALONE_HINT_S = 3.0
NO_ONE_ANSWERS = (
    "no Zenoh router or peer answers; is the robot's stack running "
    "(`mecanav up`), and reachable (--connect tcp/<host>:7447)?"
)


def connected(node: Node) -> bool:
    """True when the session reaches any router or peer."""
    info = node.session.info
    return bool(list(info.routers_zid()) or list(info.peers_zid()))


def echo(
    node: Node, name: str, count: int | None, timeout_s: float | None, full: bool
) -> int:
    """Print each message on ``name`` as one JSON line; a key expression with
    wildcards (``robot/**``) prints every mecanav message below it.

    Exit 0 when ``count`` messages came (or, without ``count``, any came
    before ``timeout_s``); 1 when the timeout ended the wait short of that.
    While nothing comes and no router or peer is connected, says so once.
    """
    try:
        expr = node.keys.resolve(name).expr
    except KeyNameError:
        if "*" not in name:
            raise
        expr = name
    lines: queue.Queue[str] = queue.Queue()
    decode = any_decoder().decode

    def on_sample(sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        try:
            message = decode(sample.payload.to_bytes())
        except (msgspec.DecodeError, msgspec.ValidationError) as err:
            log.warning("%s: not a mecanav message (%s)", key, err)
            return
        line = to_json_line(message, full)
        lines.put(line if "*" not in expr else f'{{"key":"{key}","message":{line}}}')

    node.session.declare_subscriber(expr, on_sample)
    started = time.monotonic()
    deadline = None if timeout_s is None else started + timeout_s
    hint_at: float | None = started + ALONE_HINT_S
    printed = 0
    while not node.stopping and (count is None or printed < count):
        now = time.monotonic()
        if deadline is not None and now >= deadline:
            break
        if hint_at is not None and now >= hint_at:
            hint_at = None
            if printed == 0 and not connected(node):
                log.warning("nothing on %s yet: %s", expr, NO_ONE_ANSWERS)
        try:
            line = lines.get(timeout=min(0.25, (deadline or now + 0.25) - now))
        except queue.Empty:
            continue
        print(line, flush=True)
        printed += 1
    if node.stopping:
        return 0
    if count is not None and printed < count:
        log.error(
            "got %d of %d messages on %s in %g s", printed, count, expr, timeout_s
        )
        return 1
    if printed == 0:
        log.error("nothing on %s in %g s", expr, timeout_s)
        return 1
    return 0


def pub(node: Node, name: str, payload: str, rate_hz: float | None, count: int) -> int:
    """Publish ``payload`` (JSON of the topic's type) ``count`` times."""
    topic = node.keys.resolve(name)
    try:
        template = decode_json_strict(payload.encode(), topic.type)
    except (msgspec.DecodeError, msgspec.ValidationError) as err:
        log.error(
            "%s carries %s; the JSON does not fit: %s",
            topic.expr,
            topic.type.__name__,
            err,
        )
        return 2
    period_s = 1.0 / rate_hz if rate_hz else 0.1
    # Give subscribers a moment to discover the new publisher.
    publisher = node.publisher(topic)
    node.wait(0.3)
    for i in range(count):
        message = template
        if isinstance(message, Stamped) and message.stamp_ns == 0:
            message = msgspec.structs.replace(message, stamp_ns=node.clock.now_ns())
        publisher.put(message)
        if i + 1 < count and node.wait(period_s):
            break
    node.wait(0.2)
    return 0


def call(node: Node, name: str, payload: str, timeout_s: float) -> int:
    """Send one request to a service and print its response."""
    service = node.keys.service(name)
    try:
        request = decode_json_strict(payload.encode(), service.request)
    except (msgspec.DecodeError, msgspec.ValidationError) as err:
        log.error("%s takes %s: %s", service.expr, service.request.__name__, err)
        return 2
    try:
        response = node.call(service, request, timeout_s=timeout_s)
    except ServiceError as err:
        log.error("%s: %s", service.expr, err)
        return 1
    print(to_json_line(response), flush=True)
    return 0


def check_alive(node: Node, service: str) -> int:
    """0 if ``service`` holds its liveliness token, else 1 (with a reason)."""
    try:
        token = node.keys.alive(service)
    except KeyNameError as err:
        print(err, file=sys.stderr)
        return 2
    if token in node.alive(token):
        return 0
    print(f"{service} is not alive for robot {node.keys.robot!r}", file=sys.stderr)
    return 1


def ls(node: Node, every_robot: bool) -> int:
    """List the services alive (from their liveliness tokens)."""
    pattern = "*/alive/*" if every_robot else node.keys.alive("*")
    # Our own token is not a service worth listing.
    own = node.keys.alive(node.service)
    alive = [k for k in node.alive(pattern) if k != own]
    for key in alive:
        robot, _, service = key.partition("/alive/")
        print(service if not every_robot else f"{robot}\t{service}")
    if not alive:
        print(
            "no services alive"
            + ("" if every_robot else f" for robot {node.keys.robot!r}"),
            file=sys.stderr,
        )
    return 0
