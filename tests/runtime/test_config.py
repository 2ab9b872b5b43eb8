"""Config files: defaults from the seed, errors that name file, field and reason."""

from __future__ import annotations

import pytest

from mecanav.config import ConfigError, MecanavConfig, dump_config, load_config


def test_no_file_gives_the_seed_robot():
    config = load_config(None)
    assert config.robot.counts_per_rev == 48_960
    assert config.robot.wheel_diameter_m == pytest.approx(0.075)
    assert config.robot.laser.x == pytest.approx(-0.1)
    assert config.robot.laser.yaw == pytest.approx(-1.5707963, rel=1e-6)
    assert config.robot.imu.z == pytest.approx(0.2)


def test_a_wrong_type_names_the_file_and_the_field(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text('[robot]\nwheel_diameter_m = "big"\n')
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert str(path) in str(err.value)
    assert "$.robot.wheel_diameter_m" in str(err.value)
    assert "Expected `float`" in str(err.value)


def test_a_misspelt_field_fails_loudly(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text("[robot]\nwheel_diamter_m = 0.08\n")
    with pytest.raises(ConfigError, match="unknown field `wheel_diamter_m`"):
        load_config(path)


def test_an_out_of_range_value_says_the_bound(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text("[robot]\ncounts_per_rev = 0\n")
    with pytest.raises(ConfigError, match=r"Expected `int` >= 1.*counts_per_rev"):
        load_config(path)


def test_broken_toml_reports_the_line(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text("[robot\n")
    with pytest.raises(ConfigError, match="not valid TOML.*line 1"):
        load_config(path)


def test_a_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "nope.toml")


def test_robot_name_comes_from_argument_then_environment_then_file(
    tmp_path, monkeypatch
):
    path = tmp_path / "robot.toml"
    path.write_text('name = "filebot"\n')
    assert load_config(path).name == "filebot"
    monkeypatch.setenv("MECANAV_ROBOT", "envbot")
    assert load_config(path).name == "envbot"
    assert load_config(path, robot="argbot").name == "argbot"
    with pytest.raises(ConfigError, match="robot name"):
        load_config(path, robot="bad/name")


def test_the_printed_config_loads_back_to_the_same_config(tmp_path):
    path = tmp_path / "printed.toml"
    path.write_text(dump_config(MecanavConfig()))
    assert load_config(path) == MecanavConfig()
