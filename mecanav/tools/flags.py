"""The one place command-line flags become Zenoh settings and config."""

from __future__ import annotations

import argparse
from pathlib import Path

import msgspec

from mecanav.config import MecanavConfig, load_config


def add_common_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", type=Path, help="robot config file (TOML)")
    parser.add_argument("--robot", help="robot name, the prefix of every key")
    parser.add_argument(
        "--sim-time", action="store_true", help="follow the simulator's clock"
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


def config_from_flags(args: argparse.Namespace) -> MecanavConfig:
    """The config file's settings, overridden by the flags that were given."""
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
    return msgspec.structs.replace(
        config, zenoh=zenoh, sim_time=config.sim_time or args.sim_time
    )
