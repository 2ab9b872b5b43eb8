"""The simulator's command line: run sim flags, sim worlds, up --sim."""

from __future__ import annotations

import pytest

from mecanav.cli import SIM_CONFIG, _parser, main, up_children, with_sim_flags
from mecanav.config import ConfigError, MecanavConfig, load_config


def test_sim_worlds_lists_each_built_in_world_with_its_description(capsys):
    assert main(["sim", "worlds"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == [
        "flat",
        "lab",
        "office_loop",
        "warehouse",
    ]
    assert "doorways" in lines[0] and "30 m" in lines[2]


def test_run_sim_flags_land_in_the_sim_section():
    args = _parser().parse_args(
        ["run", "sim", "--world", "flat", "--speed", "4", "--seed", "7"]
    )
    sim = with_sim_flags(MecanavConfig(), args).sim
    assert (sim.world, sim.speed, sim.seed) == ("flat", 4.0, 7)
    untouched = with_sim_flags(MecanavConfig(), _parser().parse_args(["run", "sim"]))
    assert untouched.sim == MecanavConfig().sim


def test_a_negative_speed_is_refused_with_the_field():
    args = _parser().parse_args(["run", "sim", "--speed", "-1"])
    with pytest.raises(ConfigError, match="speed"):
        with_sim_flags(MecanavConfig(), args)


def test_sim_flags_on_another_service_are_refused():
    assert main(["run", "lidar", "--world", "flat"]) == 2


def test_up_sim_starts_the_sim_and_the_pi_side_services_in_sim_time():
    args = _parser().parse_args(["up", "--sim", "--world", "warehouse"])
    children = {c.name: c.argv for c in up_children(args)}
    assert list(children) == [
        "router",
        "sim",
        "base_driver",
        "lidar",
        "imu_bridge",
        "fusion",
    ]
    for argv in children.values():
        assert argv[argv.index("--config") + 1] == str(SIM_CONFIG)
        assert "--sim-time" in argv
    assert children["sim"][-2:] == ["--world", "warehouse"]
    assert "--world" not in children["lidar"]


def test_the_sim_config_points_each_driver_at_the_sims_wires():
    config = load_config(SIM_CONFIG)
    wire = config.sim.wire
    assert config.sim_time
    assert config.base_driver.serial.port == wire.firmware_link
    assert config.lidar.port == wire.lidar_link
    assert config.imu_bridge.source == "hyperimu" == config.sim.phone.source
    assert config.imu_bridge.hyperimu.port == wire.phone_port
    assert config.imu_bridge.hyperimu.order == config.sim.phone.hyperimu_sensors
    # Both read the one phone mount: the "flat" preset (yaw −90°).
    assert config.robot.phone.preset == "flat"
    assert config.robot.phone.resolved().yaw == pytest.approx(-1.5707963267948966)
    assert config.lidar.clockwise == config.sim.lidar.clockwise
