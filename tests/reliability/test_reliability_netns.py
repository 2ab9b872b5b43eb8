"""The Wi-Fi between laptop and Pi goes: a real link cut between network namespaces.

The laptop side (``mecanav pub cmd_vel`` at 20 Hz, a Zenoh client) runs in
its own network namespace, joined to the machine by a veth pair whose two
addresses (10.200.N.1/30 and .2/30) the test makes and removes; its router
(the Pi's, ``mecanav router``) listens on the veth address and links to the
stack's. sim + base_driver run in the machine's namespace, in sim time.
``ip link set <veth> down`` cuts the link: base_driver's ``cmd_vel`` timeout
stops the robot; with the link up again the laptop's commands flow and the
robot drives on. Skips when the machine does not allow network namespaces.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass

import pytest

from harness.sim_config import run_config
from harness.stack import Part, Stack
from tests.conftest import REPO, free_port
from tests.reliability.helpers import (
    LAB_WORLD,
    Topics,
    at_rest,
    end,
    sleep_sim,
    speed,
    wait_for,
)

# Half real time: on a machine shared by many stacks, a starved driver
# process lags less in simulated time (the timings asserted are simulated).
SPEED = 0.5

pytestmark = [
    pytest.mark.slow,
    pytest.mark.timeout(150),
    pytest.mark.needs_firmware,
]


@dataclass(frozen=True)
class Veth:
    namespace: str
    host_if: str
    host_ip: str
    peer_ip: str


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


def _free_subnet() -> int:
    """A 10.200.N.0/30 that no interface here uses yet."""
    used = subprocess.run(
        ["ip", "-o", "addr", "show"], capture_output=True, text=True, check=True
    ).stdout
    for n in [*range(os.getpid() % 250, 250), *range(0, os.getpid() % 250)]:
        if f"10.200.{n}." not in used:
            return n
    pytest.skip("no free 10.200.N.0/30 subnet")


@pytest.fixture
def veth() -> Iterator[Veth]:
    """A namespace behind a veth pair, removed at the end whatever happens."""
    tag = f"{os.getpid() % 100000}"
    namespace, host_if, peer_if = f"mecanav{tag}", f"mnv{tag}h", f"mnv{tag}n"
    try:
        _ip("netns", "add", namespace)
    except FileNotFoundError:
        pytest.skip("no `ip` command (apt-get install iproute2)")
    except subprocess.CalledProcessError as err:
        pytest.skip(f"network namespaces not allowed here: {err.stderr.strip()}")
    try:
        n = _free_subnet()
        host_ip, peer_ip = f"10.200.{n}.1", f"10.200.{n}.2"
        _ip("link", "add", host_if, "type", "veth", "peer", "name", peer_if)
        _ip("link", "set", peer_if, "netns", namespace)
        _ip("addr", "add", f"{host_ip}/30", "dev", host_if)
        _ip("link", "set", host_if, "up")
        inside = ("netns", "exec", namespace, "ip")
        _ip(*inside, "link", "set", "lo", "up")
        _ip(*inside, "addr", "add", f"{peer_ip}/30", "dev", peer_if)
        _ip(*inside, "link", "set", peer_if, "up")
        yield Veth(namespace, host_if, host_ip, peer_ip)
    finally:
        subprocess.run(["ip", "link", "del", host_if], capture_output=True)
        subprocess.run(["ip", "netns", "del", namespace], capture_output=True)


def _python(*argv: str, namespace: str | None = None) -> subprocess.Popen:
    prefix = ["ip", "netns", "exec", namespace] if namespace else []
    return subprocess.Popen(
        [*prefix, sys.executable, "-m", "mecanav", *argv],
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def test_cutting_the_link_to_the_laptop_stops_the_robot(tmp_path, veth):
    world = tmp_path / "world.toml"
    world.write_text(LAB_WORLD)
    config = run_config(tmp_path, free_port(), world=str(world), speed=SPEED)
    pi_router = f"tcp/{veth.host_ip}:{free_port()}"
    with Stack(
        [Part("sim"), Part("base_driver")],
        log_dir=tmp_path,
        config=config,
        sim_time=True,
        own_router=True,
    ) as stack:
        node = stack.node
        rec = Topics(
            node,
            truth=node.keys.sim_truth,
            state=node.keys.base_state,
            cmd=node.keys.cmd_vel,
        )
        router = _python(
            "router", "--listen", pi_router, "--connect", stack.endpoint,
            "--no-multicast",
        )  # fmt: skip
        laptop = _python(
            "pub", "cmd_vel", '{"twist": {"linear": {"x": 0.2}}}',
            "-r", "20", "-n", "100000",
            "--mode", "client", "--connect", pi_router, "--no-multicast",
            namespace=veth.namespace,
        )  # fmt: skip
        try:
            wait_for(
                "the robot drives on the laptop's commands through the veth",
                lambda: (t := rec.latest("truth")) and speed(t) > 0.15,
                stack,
                timeout_s=60,
            )
            sleep_sim(node, 1.0)
            _ip("link", "set", veth.host_if, "down")
            cut_ns = node.clock.now_ns()
            sleep_sim(node, 1.5)
            stack.check()
            last_cmd_ns = max(t for t, _ in rec.all("cmd"))
            assert last_cmd_ns <= cut_ns + 50_000_000  # nothing crossed after
            moving = [
                m.stamp_ns
                for _, m in rec.all("truth")
                if m.stamp_ns > last_cmd_ns and not at_rest(m)
            ]
            rest_s = ((max(moving) if moving else last_cmd_ns) - last_cmd_ns) / 1e9
            print(f"\nveth down: robot at rest {rest_s:.3f} s after the last cmd_vel")
            # The last cmd_vel's arrival here is within a step of base_driver's.
            assert rest_s <= 0.5 + 0.05, rest_s
            assert rec.latest("state").link == "connected"

            _ip("link", "set", veth.host_if, "up")
            resumed_ns = node.clock.now_ns()
            wait_for(
                "the laptop's commands cross again and the robot drives",
                lambda: any(
                    m.stamp_ns > resumed_ns and speed(m) > 0.15
                    for _, m in rec.all("truth")[-20:]
                ),
                stack,
                timeout_s=60,
            )
            assert laptop.poll() is None and router.poll() is None
        finally:
            end(laptop)
            end(router)
