"""FusionConfig: Appendix D as defaults, robot_localization names, loud typos."""

import math
import tomllib

import msgspec
import pytest
from fusion_builders import vector

from services.fusion.config import FusionConfig


def test_defaults_are_the_seeds_appendix_d():
    """Thesis Appendix D: frequency 50, sensor_timeout 0.1, two_d_mode, frames,
    odom0 vx vy vyaw differential, imu0 yaw vyaw with gravity removed."""
    cfg = FusionConfig()
    assert cfg.frequency == 50.0 and cfg.sensor_timeout == 0.1
    assert cfg.two_d_mode and cfg.publish_tf and cfg.transform_time_offset == 0.0
    assert (cfg.map_frame, cfg.odom_frame, cfg.base_link_frame, cfg.world_frame) == (
        "map", "odom", "base_link", "odom",
    )  # fmt: skip
    (odom0,) = cfg.odom
    assert odom0.config == vector("vx", "vy", "vyaw")
    assert odom0.differential and odom0.queue_size == 10
    (imu0,) = cfg.imu
    assert imu0.config == vector("yaw", "vyaw")
    assert not imu0.differential and imu0.remove_gravitational_acceleration
    assert math.isinf(odom0.twist_rejection_threshold)


def test_process_noise_defaults_are_robot_localizations():
    cfg = FusionConfig()
    assert cfg.process_noise_covariance[0] == 0.05
    assert cfg.process_noise_covariance[5] == 0.06
    assert cfg.process_noise_covariance[11] == 0.02
    assert cfg.initial_estimate_covariance == [1e-9] * 15


def test_a_ported_toml_section_decodes():
    text = """
    frequency = 30.0
    sensor_timeout = 0.2
    process_noise_covariance = [0.05, 0.05, 0.06, 0.03, 0.03, 0.06, 0.025, 0.025,
                                0.04, 0.01, 0.01, 0.02, 0.01, 0.01, 0.015]
    [[odom]]
    key = "odom/wheel"
    config = [false, false, false, false, false, false,
              true,  true,  false, false, false, true,
              false, false, false]
    differential = true
    twist_rejection_threshold = 5.0
    [[imu]]
    key = "imu/phone"
    config = [false, false, false, false, false, true,
              false, false, false, false, false, true,
              false, false, false]
    remove_gravitational_acceleration = true
    """
    cfg = msgspec.convert(tomllib.loads(text), FusionConfig)
    assert cfg.frequency == 30.0 and cfg.odom[0].twist_rejection_threshold == 5.0


@pytest.mark.parametrize(
    ("section", "message"),
    [
        ({"frequncy": 50.0}, "frequncy"),
        ({"odom": [{"key": "odom/wheel", "config": [True] * 14}]}, "odom"),
        ({"process_noise_covariance": [0.1] * 16}, "225"),
        ({"initial_estimate_covariance": [-1.0] * 15}, ">= 0"),
        ({"sensor_timeout": 0.0}, "sensor_timeout"),
        ({"world_frame": "earth"}, "world_frame"),
    ],
)
def test_bad_sections_fail_loudly_naming_the_field(section, message):
    with pytest.raises(msgspec.ValidationError, match=message):
        msgspec.convert(section, FusionConfig)
