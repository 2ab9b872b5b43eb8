"""A service's connection to the robot: topics, latched topics, queryables, liveliness.

One ``Node`` per process. Zenoh callbacks only decode and enqueue; the
service's loop reads ``node.inputs(...)`` top to bottom. A malformed payload
is logged with its key and dropped, never raised into the service; so is a
request, or a sample of a checked type, that ``schemas.checks`` refuses (a
NaN, a position off any map): requests get an ``ok = False`` reply with
``error_code = "BadRequest"`` naming the field, and ``inputs()`` yields a
``Refused`` event in the sample's place.

Errors of ``Node.call``::

    ServiceError            the service answered ok = False (its code, its words)
    ├── ServiceUnavailable  nothing serves that key
    └── ServiceTimeout      the service did not answer in time
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Iterator
from typing import Generic, TypeVar

import msgspec
import zenoh
import zenoh.ext

from mecanav.geometry import Transform
from mecanav.runtime.clock import Clock, FollowedClock, SettableClock, WallClock
from mecanav.runtime.codec import decoder, encode
from mecanav.runtime.events import Call, Refused, Sample, Tick
from mecanav.runtime.inbox import Inbox
from mecanav.runtime.session import ZenohSettings, open_session
from mecanav.runtime.tf import TransformBuffer
from schemas import (
    Diagnostics,
    Keys,
    Message,
    Quaternion,
    Response,
    Service,
    Topic,
    Vector3,
)
from schemas.checks import CHECKED, problem
from schemas.geometry import TransformStamped
from schemas.status import Clock as ClockMessage

log = logging.getLogger(__name__)
M = TypeVar("M", bound=Message)
Req = TypeVar("Req", bound=Message)
Resp = TypeVar("Resp", bound=Response)


class ServiceError(RuntimeError):
    """A service call that did not succeed; ``code`` names the failure."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(f"{code}: {message}")
        self.code = code


class ServiceUnavailable(ServiceError):
    pass


class ServiceTimeout(ServiceError):
    pass


class Publisher(Generic[M]):
    """Publishes one topic's messages; refuses a message of the wrong type."""

    def __init__(self, topic: Topic[M], zenoh_publisher) -> None:
        self.topic = topic
        self._publisher = zenoh_publisher

    def put(self, message: M) -> None:
        if not isinstance(message, self.topic.type):
            raise TypeError(
                f"{self.topic.expr} carries {self.topic.type.__name__}, "
                f"got {type(message).__name__}"
            )
        self._publisher.put(encode(message))


class Latest(Generic[M]):
    """The newest message of a topic (sensor streams), and when it came."""

    def __init__(self) -> None:
        self.value: M | None = None
        self.received_monotonic_s = 0.0

    def _set(self, message: M) -> None:
        self.value = message
        self.received_monotonic_s = time.monotonic()

    def age_s(self) -> float:
        """Seconds since the last message; infinite before the first."""
        if self.value is None:
            return float("inf")
        return time.monotonic() - self.received_monotonic_s


class Node:
    """The process's Zenoh session, its liveliness token and its inputs.

    Parameters
    ----------
    service:
        The service's name; its token is ``<robot>/alive/<service>``.
    settings:
        How to join the Zenoh network.
    robot:
        The robot's name, the prefix of every key.
    clock:
        The clock timers read (wall clock by default). With ``sim_time`` the
        node follows the simulator's ``clock`` topic instead.
    queue_size:
        Capacity of the input queue; beyond it the oldest event is dropped.
    """

    def __init__(
        self,
        service: str,
        settings: ZenohSettings,
        robot: str = "robot",
        clock: Clock | None = None,
        sim_time: bool = False,
        queue_size: int = 1000,
    ) -> None:
        self.service = service
        self.keys = Keys(robot)
        self.keys.alive(service)
        self._settings = settings
        self._sim_time = sim_time
        self.clock: Clock = clock or (FollowedClock() if sim_time else WallClock())
        self._inbox = Inbox(queue_size)
        self._stop = threading.Event()
        self._session: zenoh.Session | None = None
        self._declared: list = []
        self._publishers: dict[str, Publisher] = {}
        # Threads of one process (a test's fake base and localizer) may
        # publish a key for the first time at once: one declares at a time.
        self._declaring = threading.Lock()
        self._inputs_declared: set[str] = set()
        self._tick_pending = threading.Event()
        self._sim_run_id: str | None = None
        self.malformed: dict[str, int] = {}
        self.refused: dict[str, int] = {}
        self._status_expr = self.keys.status(service).expr
        self._dropped_logged: dict[str, float] = {}

    # -- lifetime -----------------------------------------------------------

    def __enter__(self) -> Node:
        self._session = open_session(self._settings)
        self._declared.append(
            self._session.liveliness().declare_token(self.keys.alive(self.service))
        )
        if self._sim_time:
            self.subscribe(self.keys.clock, self._follow_sim_clock)
        log.info("%s joined as %s", self.service, self.keys.alive(self.service))
        return self

    def _follow_sim_clock(self, message: ClockMessage) -> None:
        assert isinstance(self.clock, SettableClock)
        if message.run_id != self._sim_run_id:
            if self._sim_run_id is not None:
                log.warning(
                    "the simulator restarted (run %s): clock reset to %.3f s",
                    message.run_id,
                    message.stamp_ns / 1e9,
                )
                self.clock.reset(message.stamp_ns)
            self._sim_run_id = message.run_id
        if isinstance(self.clock, FollowedClock):
            self.clock.follow(message.stamp_ns, message.speed)
        else:  # a test's clock, moved by the messages alone
            self.clock.set(message.stamp_ns)

    def __exit__(self, *exc_info) -> None:
        self.stop()
        for entity in reversed(self._declared):
            try:
                entity.undeclare()
            except zenoh.ZError as err:
                log.debug("undeclare failed at exit: %s", err)
        self._declared.clear()
        if self._session is not None:
            self._session.close()
            self._session = None

    def stop(self) -> None:
        """Ask the loop to end: ``inputs()`` returns, timers stop."""
        self._stop.set()
        self._inbox.close()
        if isinstance(self.clock, SettableClock):
            # Wake timers waiting on simulated time.
            self.clock.set(self.clock.now_ns())

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    def wait(self, timeout_s: float) -> bool:
        """Sleep up to ``timeout_s`` (wall time); True if the node was stopped."""
        return self._stop.wait(timeout_s)

    @property
    def session(self) -> zenoh.Session:
        if self._session is None:
            raise RuntimeError(
                "the node is not open: use it as `with Node(...) as node`"
            )
        return self._session

    # -- publishing ---------------------------------------------------------

    def publisher(self, topic: Topic[M]) -> Publisher[M]:
        """The (cached) publisher of ``topic``; latched topics keep their last
        sample for subscribers that join later.
        """
        existing = self._publishers.get(topic.expr)
        if existing is not None:
            return existing
        with self._declaring:
            existing = self._publishers.get(topic.expr)
            return existing or self._declare_publisher(topic)

    def _declare_publisher(self, topic: Topic[M]) -> Publisher[M]:
        zpub: zenoh.Publisher | zenoh.ext.AdvancedPublisher
        if topic.latched:
            zpub = zenoh.ext.declare_advanced_publisher(
                self.session,
                topic.expr,
                cache=zenoh.ext.CacheConfig(max_samples=1),
                publisher_detection=True,
            )
        else:
            zpub = self.session.declare_publisher(topic.expr)
        self._declared.append(zpub)
        publisher = self._publishers[topic.expr] = Publisher(topic, zpub)
        return publisher

    def publish(self, topic: Topic[M], message: M) -> None:
        """Publish ``message``; this service's own ``status/<service>``
        diagnostics also carry the node's drop counters (``counters()``)."""
        if isinstance(message, Diagnostics) and topic.expr == self._status_expr:
            message = msgspec.structs.replace(
                message, values={**self.counters(), **message.values}
            )
        self.publisher(topic).put(message)

    def counters(self) -> dict[str, float]:
        """What this node dropped since it started: ``dropped_inbox`` (input
        queue full) with ``dropped_inbox <key>`` for each key that lost some,
        ``dropped_malformed`` (payloads that did not decode) and
        ``refused`` (requests and commands whose values were refused), each
        with one ``<counter> <key>`` per key that had some."""
        by_key = dict(self._inbox.dropped_by_key)
        values = {"dropped_inbox": float(sum(by_key.values()))}
        prefix = f"{self.keys.robot}/"
        for key, count in sorted(by_key.items()):
            values[f"dropped_inbox {key.removeprefix(prefix)}"] = float(count)
        values["dropped_malformed"] = float(sum(self.malformed.values()))
        values["refused"] = float(sum(self.refused.values()))
        for name, counts in (
            ("dropped_malformed", self.malformed),
            ("refused", self.refused),
        ):
            for key, count in sorted(counts.items()):
                values[f"{name} {key.removeprefix(prefix)}"] = float(count)
        return values

    def publish_transform(
        self,
        parent: str,
        child: str,
        transform: Transform,
        stamp_ns: int,
        static: bool = False,
    ) -> None:
        """Publish the pose of ``child`` in ``parent`` on its tf key."""
        t, q = transform.translation, transform.rotation
        message = TransformStamped(
            stamp_ns=stamp_ns,
            frame_id=parent,
            child_frame_id=child,
            translation=Vector3(x=float(t[0]), y=float(t[1]), z=float(t[2])),
            rotation=Quaternion(
                x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])
            ),
        )
        topic = (
            self.keys.tf_static(parent, child)
            if static
            else self.keys.tf(parent, child)
        )
        self.publish(topic, message)

    # -- subscribing --------------------------------------------------------

    def subscribe(self, topic: Topic[M], callback: Callable[[M], None]) -> None:
        """Call ``callback`` with each decoded message (on a Zenoh thread);
        a refused one is counted and logged, never passed on."""
        self._declare_subscriber(topic, lambda key, message: callback(message))

    def _declare_subscriber(
        self,
        topic: Topic[M],
        on_message: Callable[[str, M], None],
        on_refused: Callable[[str, str], None] | None = None,
    ) -> None:
        decode = decoder(topic.type).decode
        checked = issubclass(topic.type, CHECKED)

        def on_sample(sample: zenoh.Sample) -> None:
            key = str(sample.key_expr)
            try:
                message = decode(sample.payload.to_bytes())
            except (msgspec.DecodeError, msgspec.ValidationError) as err:
                self._drop_malformed(key, topic, err)
                return
            found = problem(message) if checked else None
            if found is not None:
                self._count_refused(key, found)
                if on_refused is not None:
                    on_refused(key, found)
                return
            on_message(key, message)

        sub: zenoh.Subscriber[None] | zenoh.ext.AdvancedSubscriber[None]
        if topic.latched:
            sub = zenoh.ext.declare_advanced_subscriber(
                self.session,
                topic.expr,
                on_sample,
                history=zenoh.ext.HistoryConfig(detect_late_publishers=True),
            )
        else:
            sub = self.session.declare_subscriber(topic.expr, on_sample)
        self._declared.append(sub)

    def _drop_malformed(self, key: str, topic: Topic, err: Exception) -> None:
        self.malformed[key] = self.malformed.get(key, 0) + 1
        if self._may_log(key):
            log.warning(
                "dropped a malformed payload on %s (expected %s): %s [%d dropped]",
                key,
                topic.type.__name__,
                err,
                self.malformed[key],
            )

    def _count_refused(self, key: str, found: str) -> None:
        self.refused[key] = self.refused.get(key, 0) + 1
        if self._may_log(key):
            log.warning("refused on %s: %s [%d refused]", key, found, self.refused[key])

    def _may_log(self, key: str) -> bool:
        """At most one drop message a second per key (a flood stays one line)."""
        now = time.monotonic()
        if now - self._dropped_logged.get(key, 0.0) <= 1.0:
            return False
        self._dropped_logged[key] = now
        return True

    def latest(self, topic: Topic[M]) -> Latest[M]:
        """A holder that always has the newest message of ``topic``."""
        holder: Latest[M] = Latest()
        self.subscribe(topic, holder._set)
        return holder

    def transforms(
        self, cache_s: float = 10.0, tolerance_s: float = 0.1
    ) -> TransformBuffer:
        """A transform buffer fed by this robot's tf and tf_static keys."""
        buffer = TransformBuffer(cache_s=cache_s, tolerance_s=tolerance_s)
        self.subscribe(self.keys.tf_all, buffer.add)
        self.subscribe(self.keys.tf_static_all, lambda m: buffer.add(m, static=True))
        return buffer

    # -- the loop -----------------------------------------------------------

    def inputs(
        self,
        *sources: Topic | Service,
        tick_s: float | None = None,
        tick_clock: Clock | None = None,
    ) -> Iterator[object]:
        """Yield each input as it comes, until the node is stopped.

        ``sources`` are topics (yielded as ``Sample``, or ``Refused``) and
        services this node answers (yielded as ``Call``), with whatever other
        threads ``post()``; ``tick_s`` adds a ``Tick`` every so many
        seconds of the node's clock, or of ``tick_clock`` (a console that must
        stay responsive while the simulator is paused ticks on the wall
        clock); no backlog of ticks builds up.
        Subscriptions are declared at the call, before the first event.
        """
        for source in sources:
            if source.expr in self._inputs_declared:
                continue
            self._inputs_declared.add(source.expr)
            if isinstance(source, Service):
                self._serve(source)
            else:
                self._enqueue(source)
        if tick_s is not None:
            threading.Thread(
                target=self._tick,
                args=(int(tick_s * 1e9), tick_clock or self.clock),
                daemon=True,
            ).start()
        return self._events()

    def _events(self) -> Iterator[object]:
        while not self._stop.is_set():
            event = self._inbox.get(timeout_s=0.25)
            if event is None:
                continue
            if isinstance(event, Tick):
                self._tick_pending.clear()
            yield event

    def post(self, event: object) -> None:
        """Hand ``event`` to the input loop from another thread (a serial
        reader, a web server); it comes out of ``inputs()`` in arrival order.
        """
        self._inbox.put(event)

    def _enqueue(self, topic: Topic) -> None:
        put = self._inbox.put
        self._declare_subscriber(
            topic,
            lambda key, message: put(Sample(key=key, message=message)),
            lambda key, found: put(Refused(key=key, problem=found)),
        )

    def _serve(self, service: Service[Req, Resp]) -> None:
        decode = decoder(service.request).decode
        put = self._inbox.put

        def on_query(query: zenoh.Query) -> None:
            key = str(query.key_expr)
            payload = query.payload.to_bytes() if query.payload is not None else b""
            try:
                request = decode(payload)
            except (msgspec.DecodeError, msgspec.ValidationError) as err:
                self._drop_malformed(key, Topic(key, service.request), err)
                query.reply_err(
                    f"BadRequest: expected {service.request.__name__}: {err}".encode()
                )
                query.drop()
                return
            found = problem(request)
            if found is not None:
                self._count_refused(key, found)
                refusal = service.response(
                    ok=False, error_code="BadRequest", error=found
                )
                query.reply(query.key_expr, encode(refusal))
                query.drop()
                return

            def send(response: Response) -> None:
                if not isinstance(response, service.response):
                    raise TypeError(
                        f"{service.expr} answers {service.response.__name__}, "
                        f"got {type(response).__name__}"
                    )
                query.reply(query.key_expr, encode(response))
                query.drop()

            put(Call(key=key, request=request, _send=send))

        self._declared.append(self.session.declare_queryable(service.expr, on_query))

    def _tick(self, period_ns: int, clock: Clock) -> None:
        next_ns = clock.now_ns() + period_ns
        while clock.sleep_until(next_ns, self._stop):
            now_ns = clock.now_ns()
            if not self._tick_pending.is_set():
                self._tick_pending.set()
                self._inbox.put(Tick(now_ns=now_ns))
            next_ns += period_ns
            if not now_ns < next_ns <= now_ns + period_ns:
                # Behind (a pause), or time went back (a restarted simulator).
                next_ns = now_ns + period_ns

    # -- calling other services ---------------------------------------------

    def call(
        self, service: Service[Req, Resp], request: Req, timeout_s: float = 2.0
    ) -> Resp:
        """Ask ``service`` and wait for its response.

        Raises ``ServiceUnavailable`` when nothing serves the key,
        ``ServiceTimeout`` when it does not answer within ``timeout_s``, and
        ``ServiceError`` (with the service's code) when it answers ok = False.
        """
        if not isinstance(request, service.request):
            raise TypeError(
                f"{service.expr} takes {service.request.__name__}, "
                f"got {type(request).__name__}"
            )
        start = time.monotonic()
        replies = self.session.get(
            service.expr, payload=encode(request), timeout=timeout_s
        )
        for reply in replies:
            if reply.ok is not None:
                try:
                    response = decoder(service.response).decode(
                        reply.ok.payload.to_bytes()
                    )
                except (msgspec.DecodeError, msgspec.ValidationError) as err:
                    raise ServiceError(
                        "BadResponse",
                        f"{service.expr} sent a malformed response: {err}",
                    ) from err
                if not response.ok:
                    raise ServiceError(response.error_code or "Failed", response.error)
                return response
            assert reply.err is not None  # a reply is either ok or an error
            text = reply.err.payload.to_string()
            if "timeout" in text.lower():
                raise ServiceTimeout(
                    "Timeout", f"{service.expr} did not answer within {timeout_s} s"
                )
            code, _, message = text.partition(": ")
            raise ServiceError(code or "Failed", message or text)
        if time.monotonic() - start >= timeout_s * 0.9:
            raise ServiceTimeout(
                "Timeout", f"{service.expr} did not answer within {timeout_s} s"
            )
        raise ServiceUnavailable(
            "Unavailable",
            f"nothing serves {service.expr}: is that service running, and may "
            "this process call it ([zenoh.access]: only commanders may call "
            "what acts)?",
        )

    def alive(self, pattern: str | None = None, timeout_s: float = 1.0) -> list[str]:
        """Liveliness keys matching ``pattern`` (default: this robot's services)."""
        replies = self.session.liveliness().get(
            pattern or self.keys.alive("*"), timeout=timeout_s
        )
        return sorted(str(r.ok.key_expr) for r in replies if r.ok is not None)
