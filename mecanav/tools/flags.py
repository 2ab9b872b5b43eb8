"""The one place command-line flags become Zenoh settings and config."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import msgspec

from mecanav.config import MecanavConfig, load_config

# A tool (echo, ls, goal …) waits this long for its router unless told: a
# person should hear "no router" in seconds, not in a service's 10 s.
TOOL_CONNECT_TIMEOUT_S = 2.0


def _seconds(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected seconds above 0, got {text}")
    return value


def add_common_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", type=Path, help="robot config file (TOML)")
    parser.add_argument("--robot", help="robot name, the prefix of every key")
    parser.add_argument(
        "--sim-time", action="store_true", help="follow the simulator's clock"
    )
    parser.add_argument(
        "-v",
        "--verbose",
        action="store_true",
        help="also log the session's own news (joined as …)",
    )
    zenoh = parser.add_argument_group("zenoh")
    zenoh.add_argument("--mode", choices=["peer", "client", "router"])
    zenoh.add_argument(
        "--connect", action="append", metavar="ENDPOINT", help="e.g. tcp/10.0.0.2:7447"
    )
    zenoh.add_argument(
        "--listen", action="append", metavar="ENDPOINT", help="e.g. tcp/0.0.0.0:7447"
    )
    zenoh.add_argument(
        "--no-multicast", action="store_true", help="turn multicast scouting off"
    )
    zenoh.add_argument(
        "--connect-timeout",
        type=_seconds,
        metavar="S",
        help="how long a client waits for its router (default: [zenoh] "
        f"connect_timeout_s; tools: at most {TOOL_CONNECT_TIMEOUT_S:g} s)",
    )


def config_from_flags(args: argparse.Namespace, *, tool: bool = False) -> MecanavConfig:
    """The config file's settings, overridden by the flags that were given.

    ``tool``: for a command a person waits on, the router's connect timeout
    is at most ``TOOL_CONNECT_TIMEOUT_S`` unless ``--connect-timeout`` says.
    """
    config = load_config(args.config, robot=args.robot)
    zenoh = config.zenoh
    if args.mode:
        zenoh = msgspec.structs.replace(zenoh, mode=args.mode)
    if args.connect:
        zenoh = msgspec.structs.replace(zenoh, connect=args.connect)
    if args.listen:
        zenoh = msgspec.structs.replace(zenoh, listen=args.listen)
    if args.no_multicast:
        zenoh = msgspec.structs.replace(zenoh, multicast_scouting=False)
    timeout_s = args.connect_timeout
    if timeout_s is None and tool:
        timeout_s = min(zenoh.connect_timeout_s, TOOL_CONNECT_TIMEOUT_S)
    if timeout_s is not None:
        zenoh = msgspec.structs.replace(zenoh, connect_timeout_s=timeout_s)
    return msgspec.structs.replace(
        config, zenoh=zenoh, sim_time=config.sim_time or args.sim_time
    )
