"""``make compose-test``: build the images and smoke-test them with the Docker SDK.

Where a Docker engine answers (a user's machine), this builds the ``app``
(Pi, laptop) and ``sim`` images from the Dockerfile, starts the ``sim``
profile's first container (``mecanav up --sim``: router, simulator, Pi-side
drivers) and waits until the simulator, the drivers and fusion hold their
liveliness tokens, asked from inside the container as the compose health
checks ask (``mecanav ls --check``). Where no engine answers (CI here) it says
so and why, and exits 0: ``docker-compose config`` in the deploy tests still
checks the file.

``--engine-check`` only reports whether an engine answers (exit 0 if so).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
ENDPOINT = "tcp/127.0.0.1:7459"  # away from the compose profiles' own ports
ALIVE = ("sim", "base_driver", "lidar", "imu_bridge", "fusion")


def engine_missing() -> str:
    """Why no Docker engine can be used here, or "" when one can."""
    host = os.environ.get("DOCKER_HOST", "")
    if host and not host.startswith("unix://"):
        return ""
    socket = Path(host.removeprefix("unix://") or "/var/run/docker.sock")
    if not socket.exists():
        return f"no Docker engine: {socket} does not exist (DOCKER_HOST unset)"
    return ""


def smoke() -> int:
    import docker  # the SDK: `make compose-test` installs it where an engine is

    client = docker.from_env()
    client.ping()
    for target, extras, tag in (
        ("app", "pi", "mecanav:pi"),
        ("app", "all", "mecanav:laptop"),
        ("sim", "all", "mecanav:sim"),
    ):
        print(f"building {tag} (target {target}, extras {extras})", flush=True)
        client.images.build(
            path=str(REPO), target=target, buildargs={"EXTRAS": extras}, tag=tag
        )
    container = client.containers.run(
        "mecanav:sim",
        ["up", "--sim", "--config", "/etc/mecanav/robot.toml", "--endpoint", ENDPOINT],
        network_mode="host",
        volumes={
            str(REPO / "config" / "sim.toml"): {
                "bind": "/etc/mecanav/robot.toml",
                "mode": "ro",
            }
        },
        environment={"MECANAV_CONFIG": "/etc/mecanav/robot.toml"},
        detach=True,
    )
    try:
        deadline = time.monotonic() + 120
        waiting = list(ALIVE)
        while waiting and time.monotonic() < deadline:
            service = waiting[0]
            code, _ = container.exec_run(
                ["mecanav", "ls", "--check", service, "--mode", "client",
                 "--connect", ENDPOINT]
            )  # fmt: skip
            if code == 0:
                print(f"  {service} alive", flush=True)
                waiting.pop(0)
            else:
                time.sleep(2)  # the poll interval (each check is an exec)
        if waiting:
            print(container.logs(tail=40).decode(errors="replace"), file=sys.stderr)
            print(f"compose-test FAILED: not alive: {', '.join(waiting)}")
            return 1
    finally:
        container.stop(timeout=10)
        container.remove()
    print("compose-test passed: images built, the sim container came up healthy")
    return 0


def main(argv: list[str]) -> int:
    why = engine_missing()
    if "--engine-check" in argv:
        if why:
            print(f"compose-test SKIPPED: {why}; `make test` still validates "
                  "compose.yaml with docker-compose config")  # fmt: skip
        return 1 if why else 0
    if why:
        print(f"compose-test SKIPPED: {why}")
        return 0
    return smoke()


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
