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
from schemas import KeyNameError, Stamped

log = logging.getLogger(__name__)


def echo(
    node: Node, name: str, count: int | None, timeout_s: float | None, full: bool
) -> int:
    """Print each message on ``name`` as one JSON line; a key expression with
    wildcards (``robot/**``) prints every mecanav message below it.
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
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    printed = 0
    while not node.stopping and (count is None or printed < count):
        remaining = None if deadline is None else deadline - time.monotonic()
        if remaining is not None and remaining <= 0:
            break
        try:
            line = lines.get(timeout=min(0.25, remaining or 0.25))
        except queue.Empty:
            continue
        print(line, flush=True)
        printed += 1
    if count is not None and printed < count:
        log.error(
            "got %d of %d messages on %s before the timeout", printed, count, expr
        )
        return 1
    return 0


def pub(node: Node, name: str, payload: str, rate_hz: float | None, count: int) -> int:
    """Publish ``payload`` (JSON of the topic's type) ``count`` times."""
    topic = node.keys.resolve(name)
    try:
        template = msgspec.json.decode(payload.encode(), type=topic.type)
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
    services = {s.expr.split("/", 1)[1]: s for s in node.keys.services()}
    service = services.get(name.removeprefix(f"{node.keys.robot}/"))
    if service is None:
        log.error("no service %r; known: %s", name, ", ".join(sorted(services)))
        return 2
    try:
        request = msgspec.json.decode(payload.encode(), type=service.request)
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
