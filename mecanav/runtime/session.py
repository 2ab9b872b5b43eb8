"""Opening a Zenoh session from mecanav's settings (the one place that does)."""

from __future__ import annotations

import json
from typing import Annotated, Literal

import msgspec
import zenoh


class ZenohSettings(
    msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True
):
    """How a service joins the Zenoh network (the ``[zenoh]`` config section).

    ``mode`` peer (default; services find each other by scouting or the
    listed endpoints), client (through a router) or router. Endpoints look
    like ``tcp/192.168.1.10:7447``.
    """

    mode: Literal["peer", "client", "router"] = "peer"
    listen: list[str] = []
    connect: list[str] = []
    multicast_scouting: bool = True
    connect_timeout_s: Annotated[float, msgspec.Meta(gt=0)] = 10.0


def zenoh_config(settings: ZenohSettings) -> zenoh.Config:
    """The ``zenoh.Config`` for ``settings``, timestamps on (latching needs them)."""
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(settings.mode))
    config.insert_json5(
        "scouting/multicast/enabled", json.dumps(settings.multicast_scouting)
    )
    config.insert_json5("timestamping/enabled", "true")
    if settings.listen:
        config.insert_json5("listen/endpoints", json.dumps(settings.listen))
    if settings.connect:
        config.insert_json5("connect/endpoints", json.dumps(settings.connect))
    if settings.mode == "client":
        config.insert_json5(
            "connect/timeout_ms", json.dumps(int(settings.connect_timeout_s * 1000))
        )
    return config


def open_session(settings: ZenohSettings) -> zenoh.Session:
    """Open a session, turning Zenoh's error into one that says what to check."""
    try:
        return zenoh.open(zenoh_config(settings))
    except zenoh.ZError as err:
        raise ConnectionError(
            f"cannot open a Zenoh session (mode {settings.mode}, listen "
            f"{settings.listen or 'default'}, connect {settings.connect or 'none'}): "
            f"{err}. Is the port free, and the router reachable?"
        ) from err
