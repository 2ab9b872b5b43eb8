"""The ``mecanav`` command: run services, inspect the robot, benchmark.

Argument parsing lives here and only here; each sub-command hands parsed
values to a function that does the work.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from pathlib import Path

import msgspec

from mecanav.benchmark import report
from mecanav.config import SERVICES, ConfigError, MecanavConfig, dump_config
from mecanav.runtime import Node, setup_logging, stop_on_signals
from mecanav.tools.flags import add_common_flags, config_from_flags

log = logging.getLogger("mecanav")

BENCHES = ("transport", *SERVICES)


def run_service(name: str, config: MecanavConfig) -> int:
    """Run one service in this process until SIGINT/SIGTERM."""
    try:
        module = importlib.import_module(f"services.{name}.node")
    except ModuleNotFoundError as err:
        if err.name and err.name.startswith(f"services.{name}"):
            log.error("service %r is not part of this build yet", name)
            return 2
        log.error(
            "service %r needs %r: install it with `pip install mecanav[%s]`",
            name,
            err.name,
            name,
        )
        return 2
    with Node(name, config.zenoh, robot=config.name, sim_time=config.sim_time) as node:
        stop_on_signals(node.stop)
        module.run(config, node)
    return 0


def run_bench(name: str) -> int:
    module_name = (
        "mecanav.bench_transport" if name == "transport" else f"services.{name}.bench"
    )
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError:
        log.error("there is no benchmark %r in this build", name)
        return 2
    metrics = module.run(lambda line: print(line, file=sys.stderr, flush=True))
    sys.stdout.write(report(name, metrics).decode() + "\n")
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mecanav",
        description="A ROS-free navigation stack for a mecanum robot over Zenoh.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("run", help="run one service in the foreground")
    p.add_argument("service", choices=SERVICES)
    add_common_flags(p)

    p = sub.add_parser("up", help="start a router and several services locally")
    p.add_argument(
        "services", nargs="*", choices=[[], *SERVICES], help="default: all but sim"
    )
    p.add_argument("--sim", action="store_true", help="add the simulator, sim time")
    p.add_argument(
        "--endpoint", default="tcp/127.0.0.1:7447", help="the local router's endpoint"
    )
    p.add_argument("--config", type=Path, help="robot config file (TOML)")
    p.add_argument("--robot", help="robot name, the prefix of every key")

    p = sub.add_parser("explore", help="map an unknown world: drive to frontiers")
    p.add_argument(
        "--budget", type=float, help="stop after S seconds (default: config)"
    )
    add_common_flags(p)

    p = sub.add_parser("router", help="run a Zenoh router")
    add_common_flags(p)

    p = sub.add_parser("ls", help="list the services alive")
    p.add_argument("--all", action="store_true", help="of every robot on the network")
    add_common_flags(p)

    p = sub.add_parser("echo", help="print the messages on a key as JSON lines")
    p.add_argument("key", help="scan, odom, tf/odom/base_link, or robot/** …")
    p.add_argument("-n", "--count", type=int, help="stop after N messages")
    p.add_argument("--timeout", type=float, help="stop after S seconds")
    p.add_argument("--full", action="store_true", help="print whole arrays")
    add_common_flags(p)

    p = sub.add_parser("pub", help="publish a message given as JSON")
    p.add_argument("key", help="e.g. cmd_vel")
    p.add_argument("json", help='e.g. \'{"twist": {"linear": {"x": 0.2}}}\'')
    p.add_argument("-r", "--rate", type=float, help="messages per second")
    p.add_argument("-n", "--count", type=int, default=1)
    add_common_flags(p)

    p = sub.add_parser("call", help="send a request to a service")
    p.add_argument("service", help="e.g. slam/save_map")
    p.add_argument("json", nargs="?", default="{}")
    p.add_argument("--timeout", type=float, default=5.0)
    add_common_flags(p)

    p = sub.add_parser("config", help="show the effective configuration")
    p.add_argument("--print", action="store_true", required=True, dest="print_")
    add_common_flags(p)

    p = sub.add_parser("schemas", help="describe the messages")
    p.add_argument("--json-schema", action="store_true", required=True)
    p.add_argument("--out", type=Path, help="write to a file instead of stdout")

    p = sub.add_parser("bench", help="run a benchmark, print one JSON object")
    p.add_argument("name", choices=BENCHES)
    return parser


def _tool_node(config: MecanavConfig) -> Node:
    return Node("cli", config.zenoh, robot=config.name, sim_time=config.sim_time)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    setup_logging(args.command if args.command != "run" else args.service)
    try:
        return _dispatch(args)
    except ConfigError as err:
        log.error("%s", err)
        return 2
    except ConnectionError as err:
        log.error("%s", err)
        return 3


def _dispatch(args: argparse.Namespace) -> int:
    match args.command:
        case "run":
            config = config_from_flags(args)
            setup_logging(args.service, config.log_level)
            return run_service(args.service, config)
        case "up":
            from mecanav.tools.supervisor import plan, supervise

            names = args.services or [s for s in SERVICES if s != "sim"]
            common = []
            if args.config:
                common += ["--config", str(args.config)]
            if args.robot:
                common += ["--robot", args.robot]
            if args.sim:
                names = ["sim", *[n for n in names if n != "sim"]]
                common += ["--sim-time"]
            return supervise(plan(names, args.endpoint, common))
        case "explore":
            config = config_from_flags(args)
            if args.budget is not None:
                explore = msgspec.structs.replace(config.explore, budget_s=args.budget)
                config = msgspec.structs.replace(config, explore=explore)
            return run_service("explore", config)
        case "router":
            from mecanav.tools.router import run_router

            return run_router(config_from_flags(args))
        case "config":
            sys.stdout.write(dump_config(config_from_flags(args)))
            return 0
        case "schemas":
            from schemas import MESSAGE_TYPES

            _, components = msgspec.json.schema_components(MESSAGE_TYPES)
            text = msgspec.json.format(msgspec.json.encode(components)).decode() + "\n"
            if args.out:
                args.out.write_text(text)
            else:
                sys.stdout.write(text)
            return 0
        case "bench":
            return run_bench(args.name)
    from mecanav.tools import inspect

    config = config_from_flags(args)
    with _tool_node(config) as node:
        stop_on_signals(node.stop)
        match args.command:
            case "ls":
                return inspect.ls(node, args.all)
            case "echo":
                return inspect.echo(node, args.key, args.count, args.timeout, args.full)
            case "pub":
                return inspect.pub(node, args.key, args.json, args.rate, args.count)
            case "call":
                return inspect.call(node, args.service, args.json, args.timeout)
    raise AssertionError(f"unhandled command {args.command}")
