"""A whole mecanav stack as child processes: for integration tests, benchmarks
and the demo.

``Stack`` starts a Zenoh router on a free loopback port and each service as
``mecanav run <service>`` connected to it, waits until every service holds
its liveliness token, and gives the caller a ``Node`` on the same network.
Each child's output goes to ``<log_dir>/<service>.log``. Unlike ``mecanav
up`` it never restarts a child: a crash is a failure to report, and
``check()`` says which child died and shows the end of its log.

Errors::

    StackError   a child would not start, or died
"""

from __future__ import annotations

import logging
import os
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from mecanav.runtime import Node, ZenohSettings
from mecanav.runtime.clock import Clock

log = logging.getLogger(__name__)


class StackError(RuntimeError):
    pass


@dataclass(frozen=True)
class Part:
    """One service of the stack and the extra flags it runs with."""

    service: str
    args: tuple[str, ...] = ()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def tail(path: Path, lines: int = 30) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return "(no log)"


class Stack:
    """Start ``parts`` on their own router; use as a context manager.

    Parameters
    ----------
    parts:
        The services, in start order, each with its extra flags.
    log_dir:
        Where each child's log goes.
    config:
        The robot config file every child reads.
    robot:
        The robot's name (prefix of every key).
    sim_time:
        Children (and ``node``) follow the simulator's clock.
    start_timeout_s:
        How long the services get to come alive.
    own_router:
        Make ``node`` the router instead of starting a router process (one
        process fewer on a small machine).
    """

    def __init__(
        self,
        parts: list[Part],
        log_dir: Path,
        config: Path | None = None,
        robot: str = "robot",
        sim_time: bool = False,
        start_timeout_s: float = 60.0,
        clock: Clock | None = None,
        own_router: bool = False,
    ) -> None:
        self.parts = parts
        self.log_dir = Path(log_dir)
        self.config = config
        self.robot = robot
        self.sim_time = sim_time
        self.start_timeout_s = start_timeout_s
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self._clock = clock
        self.own_router = own_router
        self._children: dict[str, subprocess.Popen] = {}
        self._logs: dict[str, object] = {}
        self.node: Node | None = None

    def _common(self) -> list[str]:
        args = ["--robot", self.robot, "--no-multicast"]
        if self.config is not None:
            args += ["--config", str(self.config)]
        if self.sim_time:
            args.append("--sim-time")
        return args

    def _spawn(self, name: str, argv: list[str]) -> None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        log_file = open(self.log_dir / f"{name}.log", "w")  # noqa: SIM115 - closed in stop()
        self._logs[name] = log_file
        self._children[name] = subprocess.Popen(
            [sys.executable, "-m", "mecanav", *argv],
            stdout=log_file,
            stderr=subprocess.STDOUT,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
            start_new_session=True,
        )

    def __enter__(self) -> Stack:
        try:
            self.start()
        except BaseException:
            self.stop()
            raise
        return self

    def __exit__(self, *exc_info) -> None:
        self.stop()

    def start(self) -> None:
        if self.own_router:
            self.node = self._open_node(
                ZenohSettings(
                    mode="router", listen=[self.endpoint], multicast_scouting=False
                )
            )
            self.node.__enter__()
        else:
            self._spawn(
                "router", ["router", "--listen", self.endpoint, *self._common()]
            )
        for part in self.parts:
            self._spawn(
                part.service,
                [
                    "run", part.service, "--mode", "client", "--connect", self.endpoint,
                    *self._common(), *part.args,
                ],
            )  # fmt: skip
        deadline = time.monotonic() + self.start_timeout_s
        if not self.own_router:
            self._join_router(deadline)
        self.wait_alive([p.service for p in self.parts], deadline)

    def _open_node(self, settings: ZenohSettings) -> Node:
        return Node(
            "stack",
            settings,
            robot=self.robot,
            sim_time=self.sim_time,
            clock=self._clock,
        )

    def _join_router(self, deadline: float) -> None:
        self.node = self._open_node(
            ZenohSettings(
                mode="client",
                connect=[self.endpoint],
                multicast_scouting=False,
                connect_timeout_s=2.0,
            )
        )
        last_error: Exception | None = None
        while time.monotonic() < deadline:
            self.check()
            try:
                self.node.__enter__()
                return
            except ConnectionError as err:  # the router is not listening yet
                last_error = err
                time.sleep(0.2)
        raise StackError(f"could not join the stack's router: {last_error}")

    def wait_alive(self, services: list[str], deadline: float) -> None:
        """Block until every service's liveliness token is up."""
        assert self.node is not None
        wanted = {self.node.keys.alive(s) for s in services}
        while True:
            self.check()
            missing = wanted - set(self.node.alive())
            if not missing:
                log.info("stack up: %s", ", ".join(services))
                return
            if time.monotonic() > deadline:
                names = sorted(m.rsplit("/", 1)[1] for m in missing)
                logs = "\n".join(f"--- {n}.log ---\n{self.log(n)}" for n in names)
                raise StackError(
                    f"not alive after {self.start_timeout_s:.0f} s: "
                    f"{', '.join(names)}\n{logs}"
                )
            time.sleep(0.2)

    def children(self) -> dict[str, subprocess.Popen]:
        """The child processes by service name (the router as ``router``)."""
        return dict(self._children)

    def log(self, service: str, lines: int = 30) -> str:
        """The end of ``service``'s log."""
        return tail(self.log_dir / f"{service}.log", lines)

    def logs(self) -> str:
        """The end of every service's log, for a failure message."""
        return "\n".join(
            f"--- {p.service}.log ---\n{self.log(p.service)}" for p in self.parts
        )

    def check(self) -> None:
        """Raise ``StackError`` if any child has exited."""
        for name, child in self._children.items():
            code = child.poll()
            if code is not None:
                raise StackError(
                    f"{name} exited with code {code}\n--- {name}.log ---\n"
                    f"{self.log(name)}"
                )

    def stop(self, grace_s: float = 10.0) -> None:
        """SIGTERM every child (services first, router last), then SIGKILL."""
        if self.node is not None:
            try:
                self.node.__exit__(None, None, None)
            finally:
                self.node = None
        for name in reversed(list(self._children)):
            child = self._children[name]
            if child.poll() is None:
                child.terminate()
        deadline = time.monotonic() + grace_s
        for name, child in self._children.items():
            try:
                child.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                log.warning("%s did not stop within %.0f s: killing it", name, grace_s)
                child.kill()
                child.wait()
        for log_file in self._logs.values():
            log_file.close()
        self._children.clear()
        self._logs.clear()
