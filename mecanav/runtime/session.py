"""Opening a Zenoh session from mecanav's settings (the one place that does)."""

from __future__ import annotations

import json
import re
from typing import Annotated, Literal

import msgspec
import zenoh

from mecanav.settings import Section

CertName = Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z0-9][A-Za-z0-9\-.]*$")]

# Every message kind Zenoh 1.x access control filters.
ALL_MESSAGES = (
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
)


class TlsSettings(Section, frozen=True, kw_only=True):
    """Mutual TLS on ``tls/host:port`` endpoints (the ``[zenoh.tls]`` section).

    ``root_ca`` checks the other side; ``certificate`` and ``private_key``
    (PEM files, from ``mecanav certs``) are this machine's, shown on both
    listening and connecting links. Both sides must present a certificate
    signed by the CA, or the link is refused. ``verify_name``: also check
    that the certificate of the side connected to names the endpoint's host
    (the machines' addresses must then be in ``mecanav certs --hosts``);
    without it the CA's signature and the common name (which access control
    checks) identify the machine.
    """

    root_ca: str = ""
    certificate: str = ""
    private_key: str = ""
    verify_name: bool = True

    def __post_init__(self) -> None:
        given = [bool(p) for p in (self.root_ca, self.certificate, self.private_key)]
        if any(given) and not all(given):
            raise ValueError(
                "[zenoh.tls] needs all of root_ca, certificate and private_key, "
                f"got root_ca={self.root_ca!r}, certificate={self.certificate!r}, "
                f"private_key={self.private_key!r}"
            )

    @property
    def configured(self) -> bool:
        return bool(self.root_ca)


# What moves the robot or changes its pose, odometry or map: only commanders
# may put these topics or query these services (README "Security").
COMMAND_TOPICS = ("cmd_vel", "goal", "initialpose", "sim/teleport", "sim/spawn")
COMMAND_SERVICES = (
    "nav/navigate",
    "nav/cancel",
    "amcl/set_pose",
    "amcl/global_localization",
    "fusion/set_pose",
    "base/reset_odometry",
    "slam/save_map",
    "slam/reset",
    "slam/serialize",
    "slam/resume",
)
COMMAND_KEYS = tuple(f"*/{name}" for name in (*COMMAND_TOPICS, *COMMAND_SERVICES))


class AccessSettings(Section, frozen=True, kw_only=True):
    """Zenoh access control on a router (the ``[zenoh.access]`` section).

    Off unless ``enabled``. Each link the router has is one of: a machine
    (a TLS link whose certificate's common name is in ``machines`` or
    ``commanders``), a local service (a
    plain TCP link on one of ``local_interfaces``), or a stranger (anything
    else). Machines and local services may read and write every key, but
    only ``commanders`` (common names) may put, delete or query the
    ``command_keys``. Strangers may do nothing: their subscriptions,
    publications, queries and liveliness are all dropped, in both
    directions. Peers and clients ignore this section: they trust their
    router, which is where the rules hold.
    """

    enabled: bool = False
    machines: list[CertName] = msgspec.field(default_factory=lambda: ["pi", "laptop"])
    commanders: list[CertName] = msgspec.field(default_factory=lambda: ["laptop"])
    local_interfaces: list[str] = msgspec.field(default_factory=lambda: ["lo"])
    command_keys: list[str] = msgspec.field(default_factory=lambda: [*COMMAND_KEYS])


class ZenohSettings(Section, frozen=True, kw_only=True):
    """How a service joins the Zenoh network (the ``[zenoh]`` config section).

    ``mode`` peer (default; services find each other by scouting or the
    listed endpoints), client (through a router) or router. Endpoints look
    like ``tcp/192.168.1.10:7447``, or ``tls/192.168.1.10:7448`` with
    ``tls`` set. With no ``listen``, a peer listens on a free loopback port
    and a router on ``tcp/127.0.0.1:7447``: nothing is reachable from
    another machine unless the config says so. ``access.enabled`` makes a
    router enforce who may do what.
    """

    mode: Literal["peer", "client", "router"] = "peer"
    listen: list[str] = []
    connect: list[str] = []
    multicast_scouting: bool = True
    connect_timeout_s: Annotated[float, msgspec.Meta(gt=0)] = 10.0
    tls: TlsSettings = TlsSettings()
    access: AccessSettings = AccessSettings()

    def __post_init__(self) -> None:
        if self.uses_tls() and not self.tls.configured:
            raise ValueError(
                f"tls/ endpoints ({[*self.listen, *self.connect]}) need a "
                "[zenoh.tls] section with the CA, certificate and key"
            )

    def uses_tls(self) -> bool:
        return any(e.startswith("tls/") for e in (*self.listen, *self.connect))


LOOPBACK_PEER = "tcp/127.0.0.1:0"  # any free port, this machine only
LOOPBACK_ROUTER = "tcp/127.0.0.1:7447"


def listen_endpoints(settings: ZenohSettings) -> list[str]:
    """Where the process listens: the configured endpoints, else loopback
    only (Zenoh's own default is every interface, unauthenticated). A
    client listens nowhere."""
    if settings.listen or settings.mode == "client":
        return settings.listen
    return [LOOPBACK_ROUTER if settings.mode == "router" else LOOPBACK_PEER]


def zenoh_config(settings: ZenohSettings) -> zenoh.Config:
    """The ``zenoh.Config`` for ``settings``, timestamps on (latching needs them)."""
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(settings.mode))
    config.insert_json5(
        "scouting/multicast/enabled", json.dumps(settings.multicast_scouting)
    )
    config.insert_json5("timestamping/enabled", "true")
    config.insert_json5("listen/endpoints", json.dumps(listen_endpoints(settings)))
    if settings.connect:
        config.insert_json5("connect/endpoints", json.dumps(settings.connect))
    if settings.mode == "client":
        config.insert_json5(
            "connect/timeout_ms", json.dumps(int(settings.connect_timeout_s * 1000))
        )
    if settings.uses_tls():
        config.insert_json5("transport/link/tls", json.dumps(tls_json(settings.tls)))
    if settings.access.enabled and settings.mode == "router":
        config.insert_json5(
            "access_control", json.dumps(access_control_json(settings.access))
        )
    return config


def tls_json(tls: TlsSettings) -> dict:
    """Zenoh's ``transport/link/tls`` section: mutual TLS with one key pair."""
    return {
        "root_ca_certificate": tls.root_ca,
        "listen_private_key": tls.private_key,
        "listen_certificate": tls.certificate,
        "connect_private_key": tls.private_key,
        "connect_certificate": tls.certificate,
        "enable_mtls": True,
        "verify_name_on_connect": tls.verify_name,
    }


def access_control_json(access: AccessSettings) -> dict:
    """Zenoh 1.x's ``access_control`` section for ``access``.

    Deny by default; allow everything to machines and local services; deny
    commands to all but commanders (in Zenoh a matching deny rule wins over
    a matching allow rule).
    """
    rules = [
        {
            "id": "everything",
            "messages": list(ALL_MESSAGES),
            "flows": ["ingress", "egress"],
            "permission": "allow",
            "key_exprs": ["**"],
        },
        {
            "id": "no_commands",
            "messages": ["put", "delete", "query"],
            "flows": ["ingress"],
            "permission": "deny",
            "key_exprs": list(access.command_keys),
        },
    ]
    subjects, policies = [], []
    commanders = list(access.commanders)
    others = [n for n in access.machines if n not in access.commanders]
    if commanders:
        subjects.append({"id": "commanders", "cert_common_names": commanders})
        policies.append({"rules": ["everything"], "subjects": ["commanders"]})
    members = []
    if others:
        subjects.append({"id": "machines", "cert_common_names": others})
        members.append("machines")
    if access.local_interfaces:
        subjects.append(
            {
                "id": "local",
                "interfaces": list(access.local_interfaces),
                "link_protocols": ["tcp"],
            }
        )
        members.append("local")
    if members:
        policies.append({"rules": ["everything", "no_commands"], "subjects": members})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def open_session(settings: ZenohSettings) -> zenoh.Session:
    """Open a session, turning Zenoh's error into one that says what to check."""
    try:
        return zenoh.open(zenoh_config(settings))
    except zenoh.ZError as err:
        raise ConnectionError(session_error(settings, str(err))) from err


# Zenoh's errors end with the Rust source line they came from.
_RUST_SOURCE = re.compile(r"\s*at \S+\.rs:\d+\.*$")


def session_error(settings: ZenohSettings, zenoh_error: str) -> str:
    """What to tell a person whose session did not open, from Zenoh's error
    (without its Rust source path); the TLS hint only for ``tls/`` endpoints."""
    reason = _RUST_SOURCE.sub("", zenoh_error).rstrip(". ")
    tls = (
        " Are the TLS files readable, signed by the same CA?"
        if settings.uses_tls()
        else ""
    )
    if settings.mode == "client" and "Unable to connect" in reason:
        where = ", ".join(settings.connect) or "any endpoint"
        return (
            f"no Zenoh router answers at {where} (client mode, waited "
            f"{settings.connect_timeout_s:g} s): is a router running there "
            f"(`mecanav router`, `mecanav up`), and the address right?{tls}"
        )
    return (
        f"cannot open a Zenoh session (mode {settings.mode}, listen "
        f"{settings.listen or 'default'}, connect {settings.connect or 'none'}): "
        f"{reason}. Is the port free, and the router reachable?{tls}"
    )
