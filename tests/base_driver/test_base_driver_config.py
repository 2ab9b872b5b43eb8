"""BaseDriverConfig: seed defaults, typed constraints, typos fail loudly."""

from __future__ import annotations

import msgspec
import pytest

from services.base_driver.config import BaseDriverConfig


def test_defaults_are_the_documented_ones() -> None:
    c = BaseDriverConfig()
    assert c.serial.baud == 115_200
    assert c.serial.usb_vid == 0x2341
    assert c.cmd_vel_timeout_s == 0.25
    assert c.link.telemetry_rate_hz == 50.0
    assert c.link.watchdog_timeout_s == 0.3
    assert c.odometry.heading_source == "mpu"
    assert c.frames.odom == "odom" and c.frames.base == "base_link"


def test_toml_round_trip_and_partial_override() -> None:
    c = msgspec.toml.decode(
        b'[serial]\nport = "/dev/ttyACM0"\n[odometry]\nheading_source = "encoders"\n',
        type=BaseDriverConfig,
    )
    assert c.serial.port == "/dev/ttyACM0"
    assert c.odometry.heading_source == "encoders"
    assert msgspec.toml.decode(msgspec.toml.encode(c), type=BaseDriverConfig) == c


def test_unknown_field_names_its_path() -> None:
    with pytest.raises(msgspec.ValidationError, match=r"\$\.pid"):
        msgspec.toml.decode(b"[pid]\nkpp = 1.0\n", type=BaseDriverConfig)


def test_out_of_range_values_are_refused() -> None:
    with pytest.raises(msgspec.ValidationError, match="pwm_max"):
        msgspec.toml.decode(b"[pid]\npwm_max = 300\n", type=BaseDriverConfig)
    with pytest.raises(msgspec.ValidationError, match="heading_source"):
        msgspec.toml.decode(
            b'[odometry]\nheading_source = "gps"\n', type=BaseDriverConfig
        )
