"""The ``mecanav`` command: run services, inspect the robot, benchmark.

Argument parsing lives here and only here; each sub-command hands parsed
values to a function that does the work.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import math
import sys
import threading
from collections.abc import Callable
from inspect import signature
from pathlib import Path
from typing import TYPE_CHECKING

import msgspec

from mecanav.benchmark import report
from mecanav.config import (
    SERVICES,
    ConfigError,
    MecanavConfig,
    dump_config,
)
from mecanav.runtime import Node, exit_on_sigterm, setup_logging, stop_on_signals
from mecanav.runtime.memory import limit_malloc_arenas, trim_malloc_every
from mecanav.tools.extras import install_hint
from mecanav.tools.flags import add_common_flags, config_from_flags
from schemas import KeyNameError

if TYPE_CHECKING:
    from mecanav.tools.supervisor import Child

log = logging.getLogger("mecanav")

# Every benchmark: harness/<name>/bench.py, or the module BENCH_MODULES names
# (imu_bridge and explore have none).
BENCHES = (
    "transport",
    "base_driver",
    "lidar",
    "sim",
    "fusion",
    "slam",
    "amcl",
    "planner",
    "console",
    "missions",
    "soak",
    "budget",
    "hostile",
)
BENCH_MODULES = {
    "transport": "harness.transport",
    "hostile": "harness.hostile",
    "budget": "harness.demo.budget",
    "missions": "harness.planner.missions",
    "soak": "harness.sim.soak",
}
PI_SERVICES = ("base_driver", "lidar", "imu_bridge", "fusion")
# Commands that run a service in this process (the others are tools).
SERVICE_COMMANDS = ("run", "explore")
SIM_CONFIG = Path(__file__).resolve().parent.parent / "config" / "sim.toml"


def run_service(name: str, config: MecanavConfig) -> int:
    """Run one service in this process until SIGINT/SIGTERM."""
    # Before the imports: numerical libraries start their threads on load.
    limit_malloc_arenas(config.malloc_arenas)
    try:
        module = importlib.import_module(f"services.{name}.node")
    except ModuleNotFoundError as err:
        if err.name and err.name.startswith(f"services.{name}"):
            log.error("service %r is not part of this build yet", name)
            return 2
        log.error(
            "service %r needs %r: install it with `%s`",
            name,
            err.name,
            install_hint(err.name, name),
        )
        return 2
    stop_trimming = threading.Event()
    trim_malloc_every(config.malloc_trim_s, stop_trimming)
    try:
        with Node(
            name, config.zenoh, robot=config.name, sim_time=config.sim_time
        ) as node:
            stop_on_signals(node.stop)
            module.run(config, node)
    finally:
        stop_trimming.set()
    return 0


def _progress(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def run_bench(name: str, **flags: float | Path | None) -> int:
    """Run bench ``name`` with the flags given (``sim_hours``, ``speed``,
    ``datasets``, ``maps``), each refused with a clear error where that bench has no
    such option."""
    module_name = BENCH_MODULES.get(name, f"harness.{name}.bench")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as err:
        if err.name == "harness":
            log.error(
                "benchmarks live in the harness, which this install does not "
                "carry (the robot's image has none): run them from a checkout"
            )
        elif err.name and module_name.startswith(err.name):
            log.error("there is no benchmark %r in this build", name)
        else:
            log.error(
                "`bench %s` needs %r: `%s`", name, err.name, install_hint(err.name)
            )
        return 2
    options = {k: v for k, v in flags.items() if v is not None}
    accepted = signature(module.run).parameters
    for option, value in options.items():
        flag = "--" + option.replace("_", "-")
        if option not in accepted:
            log.error("`bench %s` has no %s flag", name, flag)
            return 2
        if isinstance(value, Path):
            if not value.is_dir():
                log.error("%s: expected a folder, got %s", flag, value)
                return 2
        elif not math.isfinite(value) or value <= 0:
            log.error("%s must be a number above 0, got %g", flag, value)
            return 2
    exit_on_sigterm()  # a bench's stack of processes goes down with it
    metrics = module.run(_progress, **options)
    sys.stdout.write(report(name, metrics).decode() + "\n")
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mecanav",
        description="A ROS-free navigation stack for a mecanum robot over Zenoh.",
    )
    parser.add_argument(
        "--version", action=_Version, help="print the version (and git describe)"
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("run", help="run one service in the foreground")
    p.add_argument("service", choices=SERVICES)
    add_common_flags(p)
    _add_sim_flags(p)

    p = sub.add_parser("up", help="start a router and several services locally")
    p.add_argument(
        "services",
        nargs="*",
        type=_service_name,
        metavar="SERVICE",
        help=f"{', '.join(SERVICES)} (default: all but sim)",
    )
    p.add_argument(
        "--sim",
        action="store_true",
        help="add the simulator, sim time (default: the Pi-side services, "
        "config/sim.toml)",
    )
    p.add_argument(
        "--endpoint", default="tcp/127.0.0.1:7447", help="the local router's endpoint"
    )
    p.add_argument("--config", type=Path, help="robot config file (TOML)")
    p.add_argument("--robot", help="robot name, the prefix of every key")
    _add_sim_flags(p)

    p = sub.add_parser("sim", help="the simulator's built-in worlds")
    p.add_argument("what", choices=["worlds"], help="list the built-in worlds")

    p = sub.add_parser("slam", help="map a log offline; save or resume a live session")
    slam = p.add_subparsers(dest="what", required=True)
    p = slam.add_parser("replay", help="map a recorded log offline")
    p.add_argument(
        "log",
        type=Path,
        help="a mecanav recording (.mcap), a CARMEN log (.clf[.gz]), a ROS 1 bag "
        "(.bag) or a ROS 2 bag (its folder)",
    )
    p.add_argument(
        "--out", type=Path, default=Path("out/slam"), help="map + trajectory here"
    )
    p.add_argument(
        "--config",
        type=Path,
        help="robot config: laser mount (.mcap), [slam] (bags, CARMEN logs; "
        "default: what the log says, the rest defaulted)",
    )
    p.add_argument("--robot", help="robot name of the recording's keys")
    p.add_argument("--scan-topic", help="bags: the LaserScan topic (default: the only)")
    p.add_argument(
        "--odom-topic",
        help="bags: the Odometry topic (default: the only one if any; 'none': ignore)",
    )
    p = slam.add_parser(
        "session", help="save the running SLAM's session to FILE, or resume from it"
    )
    p.add_argument("action", choices=["save", "resume"])
    p.add_argument(
        "file",
        help="the session file, relative to the SLAM's [slam] files_dir on its host",
    )
    p.add_argument("--timeout", type=float, default=60.0)
    add_common_flags(p)

    p = sub.add_parser("eval", help="score a trajectory against reference data")
    p.add_argument("what", choices=["relations"])
    p.add_argument("relations", type=Path, help="a relations file (t1 t2 x y z r p y)")
    p.add_argument("trajectory", type=Path, help="a TUM trajectory (trajectory.tum)")
    p.add_argument("--json", action="store_true", help="print the metric as JSON")

    p = sub.add_parser("explore", help="map an unknown world: drive to frontiers")
    p.add_argument(
        "--budget", type=float, help="stop after S seconds (default: config)"
    )
    add_common_flags(p)

    p = sub.add_parser("goal", help="send the robot to a pose or along waypoints")
    p.add_argument(
        "pose",
        nargs="*",
        type=float,
        metavar="X Y YAW",
        help="in the map frame: metres, metres, degrees",
    )
    p.add_argument(
        "--waypoints",
        type=Path,
        metavar="FILE",
        help="a TOML file of [[waypoints]] (x, y, yaw_deg), driven in order",
    )
    p.add_argument(
        "--wait", action="store_true", help="print progress and wait for the result"
    )
    p.add_argument("--frame", default="map", help="the goal's frame (default: map)")
    add_common_flags(p)

    p = sub.add_parser(
        "demo", help="explore, map, localize and navigate in simulation, with a report"
    )
    p.add_argument("--world", default="lab", help="built-in world (default: lab)")
    p.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="simulated seconds per second (default 1; 0: as fast as possible)",
    )
    p.add_argument("--headless", action="store_true", help="no interactive waits")
    p.add_argument(
        "--out", type=Path, default=Path("out/demo"), help="report directory"
    )
    p.add_argument("--seed", type=int, default=0, help="random seed of the run")
    p.add_argument(
        "--console-port", type=int, default=0, help="the console's port (free one)"
    )
    p.add_argument(
        "--budget",
        type=float,
        default=300.0,
        help="exploration's time budget, simulated seconds (default 300)",
    )

    p = sub.add_parser("router", help="run a Zenoh router")
    add_common_flags(p)

    p = sub.add_parser("ls", help="list the services alive")
    p.add_argument("--all", action="store_true", help="of every robot on the network")
    p.add_argument(
        "--check",
        metavar="SERVICE",
        help="print nothing; exit 0 only if SERVICE is alive (health checks)",
    )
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

    p = sub.add_parser("teleop", help="drive with the keyboard (teleop_twist_keyboard)")
    p.add_argument("--rate", type=float, default=10.0, help="cmd_vel per second")
    p.add_argument("--speed", type=float, default=0.5, help="linear speed, m/s")
    p.add_argument("--turn", type=float, default=1.0, help="angular speed, rad/s")
    p.add_argument(
        "--key-timeout",
        type=float,
        default=0.0,
        help="stop when no key came for S seconds (0: never)",
    )
    add_common_flags(p)

    p = sub.add_parser("record", help="record messages to an MCAP file")
    p.add_argument("file", type=Path, help="e.g. run.mcap")
    p.add_argument("keys", nargs="*", help="topics or key expressions (default: all)")
    p.add_argument("--duration", type=float, help="stop after S seconds")
    add_common_flags(p)

    p = sub.add_parser("play", help="publish an MCAP recording again")
    p.add_argument("file", type=Path)
    p.add_argument("--speed", type=float, default=1.0, help="time scale, e.g. 2")
    p.add_argument("--loop", action="store_true", help="start again at the end")
    add_common_flags(p)

    p = sub.add_parser("config", help="show the effective configuration")
    shown = p.add_mutually_exclusive_group()
    shown.add_argument(
        "--print", action="store_true", dest="print_", help="as TOML (the default)"
    )
    shown.add_argument(
        "--acl",
        action="store_true",
        help="who may publish and call what under [zenoh.access] (a table)",
    )
    add_common_flags(p)

    p = sub.add_parser("schemas", help="describe the messages")
    p.add_argument(
        "--json-schema",
        action="store_true",
        help="as one JSON Schema, every $ref resolved in it (the default)",
    )
    p.add_argument("--out", type=Path, help="write to a file instead of stdout")

    p = sub.add_parser("bench", help="run a benchmark, print one JSON object")
    p.add_argument("name", choices=BENCHES)
    p.add_argument(
        "--sim-hours",
        type=float,
        help="soak only: simulated hours of missions (default 1)",
    )
    p.add_argument(
        "--speed",
        type=float,
        help="budget, missions, amcl: simulated seconds per second (default 1)",
    )
    p.add_argument(
        "--datasets",
        type=Path,
        help="slam only: the folder of logs to score (default ../shared/datasets)",
    )
    p.add_argument(
        "--maps",
        type=Path,
        help="amcl only: a folder of map_server maps to localize on "
        "(default ../shared/maps)",
    )

    p = sub.add_parser("certs", help="make a CA and per-machine TLS certificates")
    p.add_argument("dir", type=Path, help="where the PEM files go, e.g. certs")
    p.add_argument(
        "--machines",
        nargs="+",
        required=True,
        help="one certificate per name, its common name (e.g. pi laptop)",
    )
    p.add_argument(
        "--hosts",
        nargs="*",
        default=[],
        help="addresses or host names the machines are reached at (for "
        "[zenoh.tls] verify_name)",
    )
    p.add_argument("--days", type=int, default=3650, help="validity, days")
    return parser


class _Version(argparse.Action):
    """``--version``: looked up only when asked (``git describe`` runs git)."""

    def __init__(self, option_strings: list[str], dest: str, help: str) -> None:
        super().__init__(option_strings, dest, nargs=0, help=help)

    def __call__(self, parser: argparse.ArgumentParser, *_: object) -> None:
        from mecanav import __version__
        from mecanav.benchmark import version

        described = version()
        source = f" ({described})" if described != __version__ else ""
        sys.stdout.write(f"mecanav {__version__}{source}\n")
        parser.exit()


def _service_name(name: str) -> str:
    """A service name given to ``up`` (``choices`` would show ``nargs='*'``'s
    empty default as a choice)."""
    if name not in SERVICES:
        raise argparse.ArgumentTypeError(
            f"invalid service {name!r} (choose from {', '.join(SERVICES)})"
        )
    return name


def _add_sim_flags(parser: argparse.ArgumentParser) -> None:
    sim = parser.add_argument_group("sim (the simulator only)")
    sim.add_argument("--world", help="built-in world name or world file ([sim] world)")
    sim.add_argument(
        "--speed",
        type=float,
        help="simulated seconds per wall second, 0 = as fast as possible",
    )
    sim.add_argument("--seed", type=int, help="random seed of the run ([sim] seed)")


def _sim_argv(args: argparse.Namespace) -> list[str]:
    """The sim flags that were given, as command-line arguments again."""
    argv = []
    for flag in ("world", "speed", "seed"):
        value = getattr(args, flag)
        if value is not None:
            argv += [f"--{flag}", str(value)]
    return argv


def with_sim_flags(config: MecanavConfig, args: argparse.Namespace) -> MecanavConfig:
    """``config`` with ``--world``, ``--speed`` and ``--seed`` put into ``[sim]``."""
    given = {
        flag: getattr(args, flag)
        for flag in ("world", "speed", "seed")
        if getattr(args, flag) is not None
    }
    if not given:
        return config
    try:
        sim = msgspec.convert(
            {**msgspec.to_builtins(config.sim), **given}, type(config.sim)
        )
    except msgspec.ValidationError as err:
        raise ConfigError(f"sim flags: {err}") from err
    return msgspec.structs.replace(config, sim=sim)


def up_children(args: argparse.Namespace) -> list[Child]:
    """What ``mecanav up`` starts: with ``--sim``, the sim and the Pi-side
    services on ``config/sim.toml`` (unless ``--config``), in sim time."""
    from mecanav.tools.supervisor import plan

    if args.sim:
        names = ["sim", *[n for n in args.services or PI_SERVICES if n != "sim"]]
    else:
        names = args.services or [s for s in SERVICES if s != "sim"]
    config_path = args.config or (SIM_CONFIG if args.sim else None)
    common = []
    if config_path:
        common += ["--config", str(config_path)]
    if args.robot:
        common += ["--robot", args.robot]
    if args.sim:
        common += ["--sim-time"]
    return plan(names, args.endpoint, common, {"sim": _sim_argv(args)})


def _subcommand(module: str, function: str) -> Callable[[argparse.Namespace], int]:
    """A sub-command that lives with its service or in the harness. Found by
    name, as services are: ``mecanav`` imports neither."""
    try:
        return getattr(importlib.import_module(module), function)
    except ModuleNotFoundError as err:
        if err.name == "harness":
            reason = "the harness, which this install does not carry"
        else:
            reason = f"{err.name!r}: `{install_hint(err.name)}`"
        return lambda args: _refuse(f"`{args.command}` needs {reason}")


def _refuse(message: str) -> int:
    log.error("%s", message)
    return 2


def _tool_node(config: MecanavConfig) -> Node:
    return Node("cli", config.zenoh, robot=config.name, sim_time=config.sim_time)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    setup_logging(args.command if args.command != "run" else args.service)
    if args.command not in SERVICE_COMMANDS and not getattr(args, "verbose", False):
        # A tool's own session joining is no news (a service's start is).
        logging.getLogger("mecanav.runtime").setLevel(logging.WARNING)
    try:
        return _dispatch(args)
    except (ConfigError, KeyNameError) as err:
        log.error("%s", err)
        return 2
    except ConnectionError as err:
        log.error("%s", err)
        return 3


def _dispatch(args: argparse.Namespace) -> int:
    match args.command:
        case "run":
            config = config_from_flags(args)
            if _sim_argv(args) and args.service != "sim":
                log.error("--world, --speed and --seed are flags of `run sim` only")
                return 2
            config = with_sim_flags(config, args)
            setup_logging(args.service, config.log_level)
            return run_service(args.service, config)
        case "up":
            from mecanav.tools.supervisor import supervise

            return supervise(up_children(args))
        case "sim":
            return _subcommand("services.sim.cli", "list_worlds")(args)
        case "slam" if args.what == "replay":
            return _subcommand("services.slam.cli", "replay")(args)
        case "eval":
            return _subcommand("services.slam.cli", "eval_relations")(args)
        case "explore":
            config = config_from_flags(args)
            if args.budget is not None:
                explore = msgspec.structs.replace(config.explore, budget_s=args.budget)
                config = msgspec.structs.replace(config, explore=explore)
            return run_service("explore", config)
        case "demo":
            return _subcommand("harness.demo.cli", "run")(args)
        case "router":
            from mecanav.tools.router import run_router

            return run_router(config_from_flags(args))
        case "config" if args.acl:
            from mecanav.tools.acl import matrix

            config = config_from_flags(args)
            sys.stdout.write(matrix(config.zenoh.access, config.name))
            return 0
        case "config":
            sys.stdout.write(dump_config(config_from_flags(args)))
            return 0
        case "schemas":
            from schemas import json_schema

            text = msgspec.json.format(msgspec.json.encode(json_schema())).decode()
            text += "\n"
            if args.out:
                args.out.write_text(text)
            else:
                sys.stdout.write(text)
            return 0
        case "bench":
            return run_bench(
                args.name,
                sim_hours=args.sim_hours,
                speed=args.speed,
                datasets=args.datasets,
                maps=args.maps,
            )
        case "certs":
            from mecanav.tools.certs import certs_command

            return certs_command(args.dir, args.machines, args.hosts, args.days)
    from mecanav.tools import inspect

    config = config_from_flags(args, tool=True)
    if args.command == "goal":
        return _goal(args, config)
    if args.command in ("teleop", "record", "play"):
        return _operate(args, config)
    with _tool_node(config) as node:
        stop_on_signals(node.stop)
        match args.command:
            case "ls" if args.check:
                return inspect.check_alive(node, args.check)
            case "ls":
                return inspect.ls(node, args.all)
            case "echo":
                return inspect.echo(node, args.key, args.count, args.timeout, args.full)
            case "pub":
                return inspect.pub(node, args.key, args.json, args.rate, args.count)
            case "call":
                return inspect.call(node, args.service, args.json, args.timeout)
            case "slam":
                service = f"slam/{'serialize' if args.action == 'save' else 'resume'}"
                payload = msgspec.json.encode({"path": args.file})
                return inspect.call(node, service, payload.decode(), args.timeout)
    raise AssertionError(f"unhandled command {args.command}")


def _goal(args: argparse.Namespace, config: MecanavConfig) -> int:
    from mecanav.tools.goal import Waypoint, WaypointsError, load_waypoints, send_goals

    if args.waypoints is not None and args.pose:
        log.error("give X Y YAW or --waypoints FILE, not both")
        return 2
    if args.waypoints is not None:
        try:
            waypoints = load_waypoints(args.waypoints)
        except WaypointsError as err:
            log.error("%s", err)
            return 2
    elif len(args.pose) == 3:
        x, y, yaw_deg = args.pose
        waypoints = [Waypoint(x=x, y=y, yaw_deg=yaw_deg)]
    else:
        log.error(
            "expected X Y YAW (metres, metres, degrees), got %d numbers", len(args.pose)
        )
        return 2
    with _tool_node(config) as node:
        stop_on_signals(node.stop)
        return send_goals(node, waypoints, args.wait, args.frame)


def _operate(args: argparse.Namespace, config: MecanavConfig) -> int:
    """teleop, record and play: operator tools with a node of their own."""
    with Node(
        args.command, config.zenoh, robot=config.name, sim_time=config.sim_time
    ) as node:
        stop_on_signals(node.stop)
        match args.command:
            case "teleop":
                from mecanav.tools.teleop import teleop

                return teleop(
                    node,
                    config.robot.limits,
                    args.rate,
                    args.speed,
                    args.turn,
                    args.key_timeout,
                )
            case "record":
                from mecanav.tools.record import record

                return record(node, args.file, args.keys, args.duration)
            case "play":
                from mecanav.tools.record import play

                if args.speed <= 0:
                    log.error("--speed must be above 0, got %g", args.speed)
                    return 2
                return play(node, args.file, args.speed, args.loop)
    raise AssertionError(f"unhandled command {args.command}")
