"""The two-machine compose profiles are secure by default; loopback dev stays plain."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from mecanav.config import ConfigError, load_config
from mecanav.tools.acl import matrix
from tests.conftest import REPO

COMPOSE = shutil.which("docker-compose")
COMMANDERS = {"router-laptop", "planner", "console"}


def resolved() -> dict:
    out = subprocess.run(
        [COMPOSE, "-f", str(REPO / "compose.yaml"), "config"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    return yaml.safe_load(out.stdout)["services"]


def endpoints(command: list[str]) -> list[str]:
    return [
        command[i + 1] for i, a in enumerate(command) if a in ("--listen", "--connect")
    ]


@pytest.mark.skipif(COMPOSE is None, reason="docker-compose is not installed")
def test_only_the_laptops_router_planner_and_console_hold_the_laptops_key():
    for name, service in resolved().items():
        keys = {
            Path(v.split(":")[0]).name
            for v in service.get("volumes", [])
            if v.split(":")[1] == "/etc/mecanav/certs/machine.key"
        }
        if name in COMMANDERS:
            assert keys == {"laptop.key"}, name
        elif name == "router-pi":
            assert keys == {"pi.key"}
        else:
            assert not keys, name


@pytest.mark.skipif(COMPOSE is None, reason="docker-compose is not installed")
def test_machines_meet_over_tls_and_plain_tcp_stays_on_loopback():
    services = resolved()
    for name, service in services.items():
        for endpoint in endpoints(service["command"]):
            protocol, address = endpoint.split("/", 1)
            if protocol == "tcp":
                assert address.startswith("127.0.0.1:"), (name, endpoint)
            else:
                assert protocol == "tls", (name, endpoint)
    assert endpoints(services["router-pi"]["command"])[-1].startswith("tls/")
    for name in ("planner", "console"):
        assert endpoints(services[name]["command"]) == ["tls/127.0.0.1:7448"]


def test_the_robot_config_turns_tls_and_access_control_on():
    zenoh = load_config(REPO / "config" / "robot.toml").zenoh
    assert zenoh.tls.configured and zenoh.tls.certificate.startswith("/etc/mecanav/")
    assert zenoh.access.enabled
    assert zenoh.access.commanders == ["laptop"]
    assert set(zenoh.access.command_keys) >= {
        "*/cmd_vel", "*/goal", "*/initialpose", "*/nav/navigate",
        "*/base/reset_odometry", "*/slam/save_map", "*/amcl/set_pose",
    }  # fmt: skip


def test_local_development_stays_plain_loopback():
    for config in (None, REPO / "config" / "sim.toml"):
        zenoh = load_config(config).zenoh
        assert not zenoh.tls.configured and not zenoh.access.enabled


def test_tls_endpoints_without_tls_settings_fail_at_load(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text('[zenoh]\nconnect = ["tls/10.0.0.2:7448"]\n')
    with pytest.raises(ConfigError, match=r"\[zenoh.tls\]"):
        load_config(path)


def test_the_readmes_access_matrix_is_the_robot_configs():
    access = load_config(REPO / "config" / "robot.toml").zenoh.access
    readme = (REPO / "README.md").read_text()
    start = readme.index("<!-- acl-matrix")
    start = readme.index("\n", start) + 1
    assert readme[start : readme.index("<!-- /acl-matrix -->")] == matrix(access)
    cli = subprocess.run(
        [sys.executable, "-m", "mecanav", "config", "--acl",
         "--config", str(REPO / "config" / "robot.toml")],
        capture_output=True, text=True, timeout=60, cwd=REPO,
    )  # fmt: skip
    assert cli.returncode == 0 and cli.stdout == matrix(access)
