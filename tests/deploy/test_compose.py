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
    assert by_profile["sim"] == {"sim", "slam-sim", "planner-sim", "console-sim"}


def test_every_service_restarts_mounts_the_one_config_and_names_a_real_service():
    for name, service in resolved().items():
        assert service["restart"] == "unless-stopped", name
        assert any(
            v.endswith(":/etc/mecanav/robot.toml:ro") for v in service["volumes"]
        )
        assert service["environment"]["MECANAV_CONFIG"] == "/etc/mecanav/robot.toml"
        command = service["command"]
        if command[0] == "run":
            assert command[1] in SERVICES and command[1] == name.removesuffix("-sim")
            assert "--connect" in command


def test_every_service_container_is_healthy_only_while_its_service_is_alive():
    for name, service in resolved().items():
        if name.startswith("router"):
            continue
        test = service["healthcheck"]["test"]
        assert test[:4] == ["CMD", "mecanav", "ls", "--check"], name
        assert test[4] == name.removesuffix("-sim") or test[4] == "sim"
        # It asks the same router the service joined.
        router = (
            service["command"][service["command"].index("--connect") + 1]
            if ("--connect" in service["command"])
            else service["command"][service["command"].index("--endpoint") + 1]
        )
        assert test[test.index("--connect") + 1] == router, name


def test_the_sim_profile_needs_no_hardware_and_runs_in_sim_time():
    services = resolved("--profile", "sim")
    sim_side = {n: s for n, s in services.items() if "sim" in s["profiles"]}
    for name, service in sim_side.items():
        assert "devices" not in service, name
        assert service["image"] == "mecanav:sim"
        assert service["build"]["target"] == "sim"
        assert any(
            v.startswith(str(REPO / "config" / "sim.toml") + ":/etc/mecanav/robot.toml")
            for v in service["volumes"]
        ), name
    assert sim_side["sim"]["command"][:2] == ["up", "--sim"]
    assert "sim_time = true" in (REPO / "config" / "sim.toml").read_text()


def test_the_dockerfile_builds_the_firmware_library_for_the_sim_image():
    text = (REPO / "Dockerfile").read_text()
    assert "make -C firmware lib" in text
    assert "ENV MECANAV_FW_LIB=/opt/mecanav/lib/libmecanav_fw.so" in text
    assert "FROM app AS sim" in text
    assert "COPY --from=firmware /src/firmware/build/libmecanav_fw.so" in text


def test_serial_devices_are_passed_through_and_overridable(monkeypatch):
    monkeypatch.setenv("MECANAV_LIDAR_PORT", "/dev/ttyAMA0")
    services = resolved()
    assert services["base_driver"]["devices"] == ["/dev/ttyACM0:/dev/ttyACM0"]
    assert services["lidar"]["devices"] == ["/dev/ttyAMA0:/dev/ttyUSB0"]


def test_the_pi_router_reaches_the_laptop_router_named_in_the_environment(monkeypatch):
    monkeypatch.setenv("MECANAV_LAPTOP_ROUTER", "tcp/192.168.1.20:7448")
    command = resolved()["router-pi"]["command"]
    assert command[-2:] == ["--connect", "tcp/192.168.1.20:7448"]
