"""compose.yaml, as Docker Compose reads it: profiles, devices, one config."""

from __future__ import annotations

import shutil
import subprocess

import pytest
import yaml

from mecanav.config import SERVICES
from tests.conftest import REPO

COMPOSE = shutil.which("docker-compose")
pytestmark = pytest.mark.skipif(
    COMPOSE is None, reason="docker-compose (Debian's package) is not installed"
)


def resolved(*args: str) -> dict:
    out = subprocess.run(
        [COMPOSE, "-f", str(REPO / "compose.yaml"), *args, "config"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    return yaml.safe_load(out.stdout)["services"]


def test_the_pi_profile_runs_the_drivers_and_fusion_and_the_laptop_the_rest():
    services = resolved()
    by_profile: dict[str, set[str]] = {}
    for name, service in services.items():
        for profile in service["profiles"]:
            by_profile.setdefault(profile, set()).add(name)
    assert by_profile["pi"] == {
        "router-pi",
        "base_driver",
        "lidar",
        "imu_bridge",
        "fusion",
    }
    assert by_profile["laptop"] == {
        "router-laptop",
        "slam",
        "amcl",
        "planner",
        "console",
    }


def test_every_service_restarts_mounts_the_one_config_and_names_a_real_service():
    for name, service in resolved().items():
        assert service["restart"] == "unless-stopped", name
        assert any(
            v.endswith(":/etc/mecanav/robot.toml:ro") for v in service["volumes"]
        )
        assert service["environment"]["MECANAV_CONFIG"] == "/etc/mecanav/robot.toml"
        command = service["command"]
        if command[0] == "run":
            assert command[1] in SERVICES and command[1] == name
            assert "--connect" in command


def test_serial_devices_are_passed_through_and_overridable(monkeypatch):
    monkeypatch.setenv("MECANAV_LIDAR_PORT", "/dev/ttyAMA0")
    services = resolved()
    assert services["base_driver"]["devices"] == ["/dev/ttyACM0:/dev/ttyACM0"]
    assert services["lidar"]["devices"] == ["/dev/ttyAMA0:/dev/ttyUSB0"]


def test_the_pi_router_reaches_the_laptop_router_named_in_the_environment(monkeypatch):
    monkeypatch.setenv("MECANAV_LAPTOP_ROUTER", "tcp/192.168.1.20:7448")
    command = resolved()["router-pi"]["command"]
    assert command[-2:] == ["--connect", "tcp/192.168.1.20:7448"]
