"""Who may drive: mutual TLS and access control with real Zenoh sessions.

The topology is the robot's (compose.yaml): a router on the Pi with the
drivers as local TCP clients, reached over TLS by the laptop; the laptop's
planner and console hold the laptop's certificate. A stand-in ``base_driver``
(a Node on the Pi router, as the real one is) records every ``cmd_vel`` it
gets. Each refused sender is checked against an allowed one sending after it
on the same router, so "never arrived" is measured against traffic that did.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterable, Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

import pytest

from mecanav.runtime import Node, ZenohSettings
from mecanav.runtime.session import (
    COMMAND_SERVICES,
    COMMAND_TOPICS,
    AccessSettings,
    TlsSettings,
    open_session,
)
from mecanav.tools.acl import allowed, roles
from mecanav.tools.certs import make_certs
from schemas import LaserScan, PoseStamped, TwistStamped, Vector3
from schemas.geometry import Twist
from schemas.requests import ResetOdometryRequest, ResetOdometryResponse
from tests.conftest import free_port, wait_matched, wait_until

pytestmark = [pytest.mark.timeout(60)]

# How long a route or a message may take on a busy machine: a bound on waits
# that end as soon as what they wait for has happened.
WAIT_S = 10.0
# After the allowed traffic has arrived: a window in which a refused message
# still on its way would show up (none may).
STRAGGLERS_S = 0.3


@pytest.fixture(scope="module")
def certs(tmp_path_factory) -> Path:
    """One CA with pi, laptop and intruder (CA-signed, but no machine of the
    robot's); a second CA's "laptop" that the robot's CA never signed."""
    root = tmp_path_factory.mktemp("certs")
    make_certs(root / "robot", ["pi", "laptop", "intruder"])
    make_certs(root / "other", ["laptop"])
    return root


def tls(certs: Path, name: str, ca: str = "robot", verify_name: bool = True):
    return TlsSettings(
        root_ca=str(certs / "robot" / "ca.pem"),
        certificate=str(certs / ca / f"{name}.pem"),
        private_key=str(certs / ca / f"{name}.key"),
        verify_name=verify_name,
    )


class Router:
    """A router with access control: TLS for machines, TCP for local services."""

    def __init__(self, certs: Path, name: str, **access) -> None:
        self.tls_port, self.tcp_port = free_port(), free_port()
        self.settings = ZenohSettings(
            mode="router",
            listen=[
                f"tls/127.0.0.1:{self.tls_port}",
                f"tcp/127.0.0.1:{self.tcp_port}",
            ],
            multicast_scouting=False,
            tls=tls(certs, name),
            access=AccessSettings(enabled=True, **access),
        )
        self.tls_endpoint = f"tls/localhost:{self.tls_port}"
        self.tcp_endpoint = f"tcp/127.0.0.1:{self.tcp_port}"


@contextmanager
def router(certs: Path, name: str = "pi", **access) -> Iterator[Router]:
    r = Router(certs, name, **access)
    with open_session(r.settings):
        yield r


def client(endpoint: str, tls_settings: TlsSettings | None = None) -> ZenohSettings:
    return ZenohSettings(
        mode="client",
        connect=[endpoint],
        multicast_scouting=False,
        connect_timeout_s=2.0,
        tls=tls_settings or TlsSettings(),
    )


class Inbox:
    """Every message a subscriber got, from any thread."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.items: list = []

    def add(self, message) -> None:
        with self.lock:
            self.items.append(message)

    def values(self) -> list[float]:
        with self.lock:
            return [m.twist.linear.x for m in self.items]

    def wait_for(self, what: str, predicate, timeout_s: float = WAIT_S) -> None:
        """Until ``predicate`` holds for the messages so far; fails with ``what``."""

        def holds() -> bool:
            with self.lock:
                return predicate(list(self.items))

        wait_until(what, holds, timeout_s)


def routed(settings: ZenohSettings, keys: Iterable[str], what: str) -> None:
    """Wait until the router has a subscriber on each of ``keys``, as a new
    session of ``settings`` (one the router tells of routes) sees it."""
    with open_session(settings) as probe:
        wait_matched(probe, keys, what, WAIT_S)


def command(x: float) -> TwistStamped:
    return TwistStamped(twist=Twist(linear=Vector3(x=x)))


@contextmanager
def base_driver(endpoint: str) -> Iterator[Inbox]:
    """A stand-in base_driver: a local client of the Pi router recording cmd_vel."""
    inbox = Inbox()
    with Node("base_driver", client(endpoint)) as node:
        node.subscribe(node.keys.cmd_vel, inbox.add)
        routed(
            client(endpoint),
            [node.keys.cmd_vel.expr],
            "the router to route cmd_vel to base_driver",
        )
        yield inbox


@contextmanager
def sending(
    settings: ZenohSettings, x: float, name: str = "sender", told: bool = True
) -> Iterator[None]:
    """Five ``cmd_vel`` at ``x`` m/s from a new node, which stays open until
    the caller has seen what arrived (no sample dies with its session).

    A ``told`` sender first waits until the router has told it of the
    subscriber; a stranger (``told=False``) is told nothing and puts at once,
    as a client may: its samples go to the router all the same.
    """
    with Node(name, settings) as node:
        if told:
            wait_matched(
                node.session,
                node.keys.cmd_vel.expr,
                f"{name} to be told of base_driver's cmd_vel subscriber",
                WAIT_S,
            )
        for _ in range(5):
            node.publish(node.keys.cmd_vel, command(x))
            time.sleep(0.02)  # paced, as a teleop sends (50 Hz)
        yield


def test_the_laptops_cmd_vel_reaches_base_driver_and_no_one_elses(certs):
    with (
        router(certs) as pi,
        base_driver(pi.tcp_endpoint) as got,
        ExitStack() as senders,
    ):
        for settings, x, told in [
            (client(pi.tls_endpoint, tls(certs, "intruder")), 1.0, False),  # stranger
            (client(pi.tls_endpoint, tls(certs, "pi")), 2.0, True),  # no commander
            (client(pi.tcp_endpoint), 3.0, True),  # a local process on the Pi
            (client(pi.tls_endpoint, tls(certs, "laptop")), 9.0, True),
        ]:
            senders.enter_context(sending(settings, x, told=told))
        got.wait_for("the laptop's 5 cmd_vel", lambda items: len(items) >= 5)
        time.sleep(STRAGGLERS_S)  # deliberate: nothing else may arrive
        assert set(got.values()) == {9.0}


def test_goal_and_initialpose_are_commands_too(certs):
    with router(certs) as pi, Node("planner", client(pi.tcp_endpoint)) as planner:
        goals = Inbox()
        planner.subscribe(planner.keys.goal, goals.add)
        planner.subscribe(planner.keys.initialpose, goals.add)
        # Each console stays open until the goals are counted (no sample
        # dies with its session).
        with ExitStack() as consoles:
            for settings in (
                client(pi.tcp_endpoint),
                client(pi.tls_endpoint, tls(certs, "laptop")),
            ):
                console = consoles.enter_context(Node("console", settings))
                wait_matched(
                    console.session,
                    console.keys.goal.expr,
                    "the console to be told of the planner's goal subscriber",
                    WAIT_S,
                )
                console.publish(console.keys.goal, PoseStamped(frame_id="map"))
            goals.wait_for("the laptop's goal", lambda items: len(items) >= 1)
            time.sleep(STRAGGLERS_S)  # deliberate: nothing else may arrive
        with goals.lock:
            assert len(goals.items) == 1  # the laptop's, not the local one's


def test_a_stranger_with_a_ca_signed_certificate_cannot_read(certs):
    """Its subscription is refused: the Pi's scans flow to the laptop only."""
    with router(certs) as pi:
        laptop_scans, stranger_scans = Inbox(), Inbox()
        with (
            Node("lidar", client(pi.tcp_endpoint)) as lidar,
            Node("laptop", client(pi.tls_endpoint, tls(certs, "laptop"))) as laptop,
            Node(
                "stranger", client(pi.tls_endpoint, tls(certs, "intruder"))
            ) as stranger,
        ):
            # The stranger's subscription first: sent before the laptop's
            # that the lidar waits for.
            stranger.subscribe(stranger.keys.scan, stranger_scans.add)
            laptop.subscribe(laptop.keys.scan, laptop_scans.add)
            wait_matched(
                lidar.session,
                lidar.keys.scan.expr,
                "the lidar to be told of the laptop's scan subscriber",
                WAIT_S,
            )
            for _ in range(10):
                lidar.publish(lidar.keys.scan, LaserScan(frame_id="laser"))
                time.sleep(0.02)  # paced, as a lidar sends
            laptop_scans.wait_for("the laptop's 10 scans", lambda i: len(i) == 10)
            time.sleep(STRAGGLERS_S)  # deliberate: the stranger may get none
            assert not stranger_scans.items
            # Nor can it see who is alive (it knows only its own token).
            assert stranger.alive() == [stranger.keys.alive("stranger")]
            assert lidar.keys.alive("stranger") not in laptop.alive()


def test_a_stranger_cannot_call_a_service(certs):
    with router(certs) as pi:
        with Node("base_driver", client(pi.tcp_endpoint)) as driver:
            calls = []

            def serve() -> None:
                for event in driver.inputs(driver.keys.reset_odometry):
                    calls.append(event.request)
                    event.reply(ResetOdometryResponse(ok=True))

            thread = threading.Thread(target=serve, daemon=True)
            thread.start()
            with Node("laptop", client(pi.tls_endpoint, tls(certs, "laptop"))) as lap:
                wait_matched(
                    lap.session,
                    lap.keys.reset_odometry.expr,
                    "the laptop to be told of base_driver's reset_odometry",
                    WAIT_S,
                    queryables=True,
                )
                assert lap.call(lap.keys.reset_odometry, ResetOdometryRequest()).ok
            # A stranger is told of no queryable (nothing to wait for): it
            # asks at once, as the laptop could have.
            with Node(
                "stranger", client(pi.tls_endpoint, tls(certs, "intruder"))
            ) as stranger:
                with pytest.raises(Exception, match="(?i)unavailable|timeout|no "):
                    stranger.call(
                        stranger.keys.reset_odometry,
                        ResetOdometryRequest(),
                        timeout_s=1.0,
                    )
            driver.stop()
            thread.join(timeout=5)
            assert len(calls) == 1


@pytest.mark.parametrize(
    "who", ["no certificate", "another CA's laptop"], ids=["no-cert", "other-ca"]
)
def test_without_the_robots_credentials_a_client_cannot_even_connect(certs, who):
    with router(certs) as pi:
        if who == "no certificate":
            settings = ZenohSettings(
                mode="client",
                connect=[pi.tls_endpoint],
                multicast_scouting=False,
                connect_timeout_s=2.0,
                tls=TlsSettings(
                    root_ca=str(certs / "robot" / "ca.pem"),
                    certificate=str(certs / "robot" / "missing.pem"),
                    private_key=str(certs / "robot" / "missing.key"),
                ),
            )
        else:
            settings = client(pi.tls_endpoint, tls(certs, "laptop", ca="other"))
        with pytest.raises(ConnectionError):
            open_session(settings).close()


def test_a_tls_client_that_presents_no_certificate_is_refused(certs):
    """Only the CA to check the router with, no key pair of its own: the
    router's mutual TLS refuses the link."""
    import json

    import zenoh

    with router(certs) as pi:
        config = zenoh.Config()
        config.insert_json5("mode", '"client"')
        config.insert_json5("scouting/multicast/enabled", "false")
        config.insert_json5("connect/endpoints", json.dumps([pi.tls_endpoint]))
        config.insert_json5("connect/timeout_ms", "2000")
        config.insert_json5(
            "transport/link/tls/root_ca_certificate",
            json.dumps(str(certs / "robot" / "ca.pem")),
        )
        with pytest.raises(zenoh.ZError):
            zenoh.open(config).close()


def test_plain_tcp_from_outside_the_local_interfaces_may_do_nothing(certs):
    """With no interface trusted (as a LAN address would be), a plain TCP
    client is a stranger: its commands are dropped and it reads nothing."""
    with router(certs, local_interfaces=[]) as pi:
        with Node("laptop", client(pi.tls_endpoint, tls(certs, "laptop"))) as lap:
            got = Inbox()
            lap.subscribe(lap.keys.cmd_vel, got.add)
            routed(
                client(pi.tls_endpoint, tls(certs, "laptop")),
                [lap.keys.cmd_vel.expr],
                "the router to route cmd_vel to the laptop",
            )
            # The outsider is told nothing (nothing to wait for): it
            # subscribes and puts at once; the console's link and routes
            # come after.
            with Node("outsider", client(pi.tcp_endpoint)) as outsider:
                seen = Inbox()
                outsider.subscribe(outsider.keys.cmd_vel, seen.add)
                outsider.publish(outsider.keys.cmd_vel, command(5.0))
                with Node(
                    "console", client(pi.tls_endpoint, tls(certs, "laptop"))
                ) as console:
                    wait_matched(
                        console.session,
                        console.keys.cmd_vel.expr,
                        "the console to be told of the laptop's cmd_vel subscriber",
                        WAIT_S,
                    )
                    console.publish(console.keys.cmd_vel, command(9.0))
                    got.wait_for(
                        "the console's cmd_vel at the laptop",
                        lambda items: 9.0 in [m.twist.linear.x for m in items],
                    )
                    time.sleep(STRAGGLERS_S)  # deliberate: nothing else may arrive
                assert got.values() == [9.0]
                assert seen.values() == [5.0]  # only its own, delivered locally


def test_two_routers_over_tls_carry_the_planners_commands_only(certs):
    """compose.yaml's two machines: the Pi router connects to the laptop
    router over TLS (name checks off, as by IP address); the laptop's
    planner holds the laptop certificate, its SLAM is a plain local client."""
    with router(certs, "laptop") as laptop:
        pi_settings = ZenohSettings(
            mode="router",
            listen=[f"tcp/127.0.0.1:{free_port()}"],
            connect=[f"tls/127.0.0.1:{laptop.tls_port}"],
            multicast_scouting=False,
            tls=tls(certs, "pi", verify_name=False),
            access=AccessSettings(enabled=True),
        )
        with open_session(pi_settings):
            pi_tcp = pi_settings.listen[0]
            with (
                base_driver(pi_tcp) as got,
                sending(client(laptop.tcp_endpoint), 1.0, "slam"),
                sending(
                    client(laptop.tls_endpoint, tls(certs, "laptop")), 9.0, "planner"
                ),
            ):
                got.wait_for("the planner's 5 cmd_vel", lambda items: len(items) >= 5)
                time.sleep(STRAGGLERS_S)  # deliberate: nothing else may arrive
                assert set(got.values()) == {9.0}


def test_only_the_commander_may_publish_or_call_what_acts_as_the_matrix_says(certs):
    """Every acting topic and service, from every role over its real link;
    what arrives is exactly what ``mecanav config --acl`` calls allowed."""
    access = AccessSettings(enabled=True)
    settings = {
        frozenset({"commanders"}): lambda pi: client(
            pi.tls_endpoint, tls(certs, "laptop")
        ),
        frozenset({"machines"}): lambda pi: client(pi.tls_endpoint, tls(certs, "pi")),
        frozenset({"local"}): lambda pi: client(pi.tcp_endpoint),
        frozenset(): lambda pi: client(pi.tls_endpoint, tls(certs, "intruder")),
    }
    arrived, lock = set(), threading.Lock()

    def record(key: str, payload: bytes) -> None:
        with lock:
            arrived.add((key.removeprefix("robot/"), payload.decode()))

    with router(certs) as pi, open_session(client(pi.tcp_endpoint)) as robot:
        for name in COMMAND_TOPICS:
            robot.declare_subscriber(
                f"robot/{name}",
                lambda s: record(str(s.key_expr), s.payload.to_bytes()),
            )
        for name in COMMAND_SERVICES:

            def answer(query) -> None:
                record(str(query.key_expr), query.payload.to_bytes())
                query.reply(query.key_expr, b"ok")

            robot.declare_queryable(f"robot/{name}", answer)
        topics = [f"robot/{name}" for name in COMMAND_TOPICS]
        services = [f"robot/{name}" for name in COMMAND_SERVICES]
        with open_session(client(pi.tcp_endpoint)) as probe:
            wait_matched(probe, topics, "the router to route every topic", WAIT_S)
            wait_matched(
                probe,
                services,
                "the router to serve every service",
                WAIT_S,
                queryables=True,
            )
        expected = set()
        # The commander last: once its samples are in, the refused roles'
        # earlier ones would have been too.
        for role in sorted(roles(access), key=lambda r: "commanders" in r.subjects):
            with open_session(settings[role.subjects](pi)) as session:
                # Routes of a new link: a role with a policy is told of the
                # robot's subscribers and queryables; a stranger of none
                # (nothing to wait for: it sends at once).
                if role.subjects:
                    told = f"{role.name} to be told of the robot's"
                    wait_matched(session, topics, f"{told} subscribers", WAIT_S)
                    wait_matched(
                        session,
                        services,
                        f"{told} queryables",
                        WAIT_S,
                        queryables=True,
                    )
                for name in COMMAND_TOPICS:
                    session.put(f"robot/{name}", role.name.encode())
                replies = [
                    session.get(
                        f"robot/{name}", payload=role.name.encode(), timeout=1.0
                    )
                    for name in COMMAND_SERVICES
                ]
                for handler in replies:
                    list(handler)  # until answered or timed out
                if "commanders" in role.subjects:
                    wanted = {(name, role.name) for name in COMMAND_TOPICS}

                    def all_in(wanted=wanted) -> bool:
                        with lock:
                            return wanted <= arrived

                    wait_until(
                        "the commander's sample on every command topic",
                        all_in,
                        WAIT_S,
                    )
            for name, message in [
                *((n, "put") for n in COMMAND_TOPICS),
                *((n, "query") for n in COMMAND_SERVICES),
            ]:
                if allowed(access, role, message, f"robot/{name}"):
                    expected.add((name, role.name))
    assert {role for _, role in expected} == {"TLS `laptop` (commander)"}
    assert len(expected) == len(COMMAND_TOPICS) + len(COMMAND_SERVICES)
    assert arrived == expected
