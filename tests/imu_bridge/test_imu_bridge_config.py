"""The imu_bridge config: seed defaults, checks, building the core; core purity."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from mecanav.robot import PhoneMount
from services.imu_bridge.build import bridge, mounting, sensors, source
from services.imu_bridge.config import ImuBridgeConfig
from services.imu_bridge.core import Mounting, SensorKind
from services.imu_bridge.sources import HyperImuTcpSource, SensorServerSource


def test_defaults_are_the_seeds_covariances_and_half_second_staleness() -> None:
    cfg = ImuBridgeConfig()
    c = cfg.covariance
    assert (c.orientation, c.angular_velocity, c.linear_acceleration) == (
        0.001,
        0.0025,
        0.01,
    )
    assert cfg.stale_after_s == 0.5
    assert (cfg.frame_id, cfg.output_frame_id) == ("imu", "base_link")
    assert cfg.hyperimu.port == 2055 and cfg.sensorserver.port == 8080


def test_rpy_phone_mount_from_toml() -> None:
    phone = msgspec.toml.decode(
        b'preset = "rpy"\nyaw = 1.5707963267948966\n', type=PhoneMount
    )
    np.testing.assert_allclose(
        mounting(phone.resolved()).vector([1.0, 0.0, 0.0]), [0, 1, 0], atol=1e-12
    )


@pytest.mark.parametrize("preset", ["flat", "upright"])
def test_robot_phone_presets_are_the_bridges_preset_rotations(preset) -> None:
    from_robot = mounting(PhoneMount(preset=preset).resolved())
    np.testing.assert_allclose(
        from_robot.rotation, Mounting.preset(preset).rotation, atol=1e-12
    )


def test_angles_beside_a_preset_are_refused() -> None:
    with pytest.raises(msgspec.ValidationError, match='set preset = "rpy"'):
        msgspec.convert({"preset": "flat", "yaw": 1.0}, PhoneMount)


def test_hyperimu_order_decides_the_watched_sensors() -> None:
    cfg = msgspec.convert(
        {"source": "hyperimu", "hyperimu": {"order": ["gyroscope", "magnetometer"]}},
        ImuBridgeConfig,
    )
    assert sensors(cfg) == (SensorKind.GYROSCOPE,)


def test_typos_fail_loudly_naming_the_path() -> None:
    with pytest.raises(msgspec.ValidationError, match=r"\$\.hyperimu"):
        msgspec.convert({"hyperimu": {"prot": 1}}, ImuBridgeConfig)
    with pytest.raises(msgspec.ValidationError, match=r"\$\.stale_after_s"):
        msgspec.convert({"stale_after_s": 0}, ImuBridgeConfig)


def test_source_and_bridge_follow_the_config() -> None:
    assert isinstance(source(ImuBridgeConfig(), lambda: 0), SensorServerSource)
    tcp = msgspec.convert(
        {"source": "hyperimu", "hyperimu": {"transport": "tcp"}}, ImuBridgeConfig
    )
    assert isinstance(source(tcp, lambda: 0), HyperImuTcpSource)
    assert bridge(ImuBridgeConfig(), PhoneMount()).status(0).published == 0
    with pytest.raises(ValueError, match="mpu"):
        source(msgspec.convert({"source": "mpu"}, ImuBridgeConfig), lambda: 0)
    assert math.isclose(ImuBridgeConfig().clock.window_s, 30.0)
