"""Who may do what: the access-control matrix of a ``[zenoh.access]`` section.

Read from the very rules the router is given (``access_control_json``), with
Zenoh's semantics: a message is allowed when an allow rule of one of the
link's policies matches it and no deny rule does; otherwise the default
(deny) holds. ``mecanav config --acl`` prints it; README "Security" shows
the robot's, and a test keeps the two equal and checks them against real
routers.
"""

from __future__ import annotations

from dataclasses import dataclass

import zenoh

from mecanav.runtime.session import (
    COMMAND_SERVICES,
    COMMAND_TOPICS,
    AccessSettings,
    access_control_json,
)


@dataclass(frozen=True)
class Role:
    """One kind of link to a router, and the subject ids it matches."""

    name: str
    subjects: frozenset[str]


def roles(access: AccessSettings) -> list[Role]:
    """A commander, another machine, a local service, a stranger."""
    found = [
        Role(f"TLS `{name}` (commander)", frozenset({"commanders"}))
        for name in access.commanders
    ]
    found += [
        Role(f"TLS `{name}`", frozenset({"machines"}))
        for name in access.machines
        if name not in access.commanders
    ]
    if access.local_interfaces:
        interfaces = ", ".join(access.local_interfaces)
        found.append(Role(f"local TCP ({interfaces})", frozenset({"local"})))
    found.append(Role("anyone else", frozenset()))
    return found


def allowed(access: AccessSettings, role: Role, message: str, key: str) -> bool:
    """Whether the router lets ``message`` (a Zenoh ACL message type) on
    ``key`` in from a link of ``role``."""
    acl = access_control_json(access)
    rules = {rule["id"]: rule for rule in acl["rules"]}
    applying = [
        rules[rule_id]
        for policy in acl["policies"]
        if role.subjects.intersection(policy["subjects"])
        for rule_id in policy["rules"]
    ]

    def matches(rule: dict) -> bool:
        return (
            message in rule["messages"]
            and "ingress" in rule["flows"]
            and any(
                zenoh.KeyExpr(expr).intersects(zenoh.KeyExpr(key))
                for expr in rule["key_exprs"]
            )
        )

    if any(r["permission"] == "deny" and matches(r) for r in applying):
        return False
    if any(r["permission"] == "allow" and matches(r) for r in applying):
        return True
    return acl["default_permission"] == "allow"


def matrix(access: AccessSettings, robot: str = "robot") -> str:
    """The matrix as a Markdown table: a row per acting topic and service,
    one for every other key, a column per role."""
    if not access.enabled:
        return "access control is off: every link may do everything\n"
    cols = roles(access)
    rows: list[tuple[str, str, str]] = [
        (f"`{name}` (publish)", "put", f"{robot}/{name}") for name in COMMAND_TOPICS
    ]
    rows += [
        (f"`{name}` (call)", "query", f"{robot}/{name}") for name in COMMAND_SERVICES
    ]
    rows += [
        ("any other key (publish)", "put", f"{robot}/scan"),
        ("any key (subscribe)", "declare_subscriber", f"{robot}/scan"),
        ("liveliness (`alive/…`)", "liveliness_token", f"{robot}/alive/x"),
    ]
    lines = [
        "| key | " + " | ".join(role.name for role in cols) + " |",
        "|---|" + "---|" * len(cols),
    ]
    for label, message, key in rows:
        cells = [
            "allowed" if allowed(access, role, message, key) else "refused"
            for role in cols
        ]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
