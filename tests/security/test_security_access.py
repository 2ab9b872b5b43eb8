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
from collections.abc import Iterator
from contextlib import contextmanager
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
from tests.conftest import free_port

pytestmark = [pytest.mark.timeout(60)]

SETTLE_S = 0.5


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

    def wait_for(self, predicate, timeout_s: float = 5.0) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                if predicate(list(self.items)):
                    return True
            time.sleep(0.02)
        return False


def command(x: float) -> TwistStamped:
    return TwistStamped(twist=Twist(linear=Vector3(x=x)))


@contextmanager
def base_driver(endpoint: str) -> Iterator[Inbox]:
    """A stand-in base_driver: a local client of the Pi router recording cmd_vel."""
    inbox = Inbox()
    with Node("base_driver", client(endpoint)) as node:
        node.subscribe(node.keys.cmd_vel, inbox.add)
        time.sleep(SETTLE_S)
        yield inbox


def send(settings: ZenohSettings, x: float, name: str = "sender") -> None:
    with Node(name, settings) as node:
        time.sleep(SETTLE_S)
        for _ in range(5):
            node.publish(node.keys.cmd_vel, command(x))
            time.sleep(0.02)
        time.sleep(0.2)


def test_the_laptops_cmd_vel_reaches_base_driver_and_no_one_elses(certs):
    with router(certs) as pi, base_driver(pi.tcp_endpoint) as got:
        send(client(pi.tls_endpoint, tls(certs, "intruder")), 1.0)  # CA-signed stranger
        send(client(pi.tls_endpoint, tls(certs, "pi")), 2.0)  # a machine, no commander
        send(client(pi.tcp_endpoint), 3.0)  # a local process on the Pi
        send(client(pi.tls_endpoint, tls(certs, "laptop")), 9.0)
        assert got.wait_for(lambda items: len(items) >= 5)
        time.sleep(0.3)
        assert set(got.values()) == {9.0}


def test_goal_and_initialpose_are_commands_too(certs):
    with router(certs) as pi, Node("planner", client(pi.tcp_endpoint)) as planner:
        goals = Inbox()
        planner.subscribe(planner.keys.goal, goals.add)
        planner.subscribe(planner.keys.initialpose, goals.add)
        time.sleep(SETTLE_S)
        for settings in (
            client(pi.tcp_endpoint),
            client(pi.tls_endpoint, tls(certs, "laptop")),
        ):
            with Node("console", settings) as console:
                time.sleep(SETTLE_S)
                console.publish(console.keys.goal, PoseStamped(frame_id="map"))
                time.sleep(0.3)
        assert goals.wait_for(lambda items: len(items) >= 1)
        time.sleep(0.3)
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
            laptop.subscribe(laptop.keys.scan, laptop_scans.add)
            stranger.subscribe(stranger.keys.scan, stranger_scans.add)
            time.sleep(SETTLE_S)
            for _ in range(10):
                lidar.publish(lidar.keys.scan, LaserScan(frame_id="laser"))
                time.sleep(0.02)
            assert laptop_scans.wait_for(lambda items: len(items) == 10)
            time.sleep(0.3)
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
            time.sleep(SETTLE_S)
            with Node("laptop", client(pi.tls_endpoint, tls(certs, "laptop"))) as lap:
                time.sleep(SETTLE_S)
                assert lap.call(lap.keys.reset_odometry, ResetOdometryRequest()).ok
            with Node(
                "stranger", client(pi.tls_endpoint, tls(certs, "intruder"))
            ) as stranger:
                time.sleep(SETTLE_S)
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
            time.sleep(SETTLE_S)
            with Node("outsider", client(pi.tcp_endpoint)) as outsider:
                seen = Inbox()
                outsider.subscribe(outsider.keys.cmd_vel, seen.add)
                time.sleep(SETTLE_S)
                outsider.publish(outsider.keys.cmd_vel, command(5.0))
                with Node(
                    "console", client(pi.tls_endpoint, tls(certs, "laptop"))
                ) as console:
                    time.sleep(SETTLE_S)
                    console.publish(console.keys.cmd_vel, command(9.0))
                    assert got.wait_for(
                        lambda items: 9.0 in [m.twist.linear.x for m in items]
                    )
                    time.sleep(0.3)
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
            with base_driver(pi_tcp) as got:
                send(client(laptop.tcp_endpoint), 1.0, "slam")
                send(client(laptop.tls_endpoint, tls(certs, "laptop")), 9.0, "planner")
                assert got.wait_for(lambda items: len(items) >= 5)
                time.sleep(0.3)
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
        time.sleep(SETTLE_S)
        expected = set()
        # The commander last: once its samples are in, the refused roles'
        # earlier ones would have been too.
        for role in sorted(roles(access), key=lambda r: "commanders" in r.subjects):
            with open_session(settings[role.subjects](pi)) as session:
                time.sleep(SETTLE_S)  # routes of a new link (no event to wait on)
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
                    deadline = time.monotonic() + 10.0
                    while time.monotonic() < deadline:
                        with lock:
                            if wanted <= arrived:
                                break
                        time.sleep(0.02)
            for name, message in [
                *((n, "put") for n in COMMAND_TOPICS),
                *((n, "query") for n in COMMAND_SERVICES),
            ]:
                if allowed(access, role, message, f"robot/{name}"):
                    expected.add((name, role.name))
    assert {role for _, role in expected} == {"TLS `laptop` (commander)"}
    assert len(expected) == len(COMMAND_TOPICS) + len(COMMAND_SERVICES)
    assert arrived == expected
