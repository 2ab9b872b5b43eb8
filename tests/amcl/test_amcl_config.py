"""AmclConfig carries the seed's amcl parameters (thesis Table 6.1, Appendix F)."""

from __future__ import annotations

import msgspec
import pytest

from services.amcl.config import AmclConfig


def test_defaults_are_the_seeds_table_6_1():
    c = AmclConfig()
    assert (c.base_frame_id, c.odom_frame_id) == ("base_link", "odom")
    assert (c.filter.kld_err, c.filter.kld_z) == (0.05, 0.99)
    assert (c.filter.min_particles, c.filter.max_particles) == (500, 2000)
    assert (c.filter.recovery_alpha_slow, c.filter.recovery_alpha_fast) == (0.001, 0.1)
    assert (c.filter.update_min_d, c.filter.update_min_a) == (0.2, 0.2)
    assert c.filter.resample_interval == 1
    assert c.transform_tolerance_s == 1.25
    assert c.odom.model == "omni"
    assert (c.odom.alpha1, c.odom.alpha2, c.odom.alpha3, c.odom.alpha4) == (
        0.25,
        0.25,
        0.25,
        0.25,
    )
    assert c.odom.alpha5 == 0.1
    assert c.laser.model == "likelihood_field"
    assert c.laser.max_beams == 60
    assert (c.laser.z_hit, c.laser.z_short, c.laser.z_max, c.laser.z_rand) == (
        0.5,
        0.05,
        0.05,
        0.5,
    )
    # sigma_hit is ours (the seed's 0.2 is too flat for the office corridor).
    assert (c.laser.sigma_hit, c.laser.lambda_short) == (0.1, 0.1)
    assert c.laser.likelihood_max_dist == 2.0
    assert not c.use_initial_pose  # global localization at start


def test_models_are_chosen_by_name_and_a_bad_name_fails_with_its_path():
    c = msgspec.convert(
        {"odom": {"model": "diff"}, "laser": {"model": "beam"}}, AmclConfig
    )
    assert (c.odom.model, c.laser.model) == ("diff", "beam")
    with pytest.raises(msgspec.ValidationError, match=r"\$\.odom\.model"):
        msgspec.convert({"odom": {"model": "holonomic"}}, AmclConfig)


def test_unknown_fields_and_out_of_range_values_fail():
    with pytest.raises(msgspec.ValidationError, match="max_particle"):
        msgspec.convert({"filter": {"max_particle": 10}}, AmclConfig)
    with pytest.raises(msgspec.ValidationError, match=r"\$\.laser\.sigma_hit"):
        msgspec.convert({"laser": {"sigma_hit": 0.0}}, AmclConfig)


def test_config_survives_a_toml_round_trip():
    c = AmclConfig()
    assert msgspec.toml.decode(msgspec.toml.encode(c), type=AmclConfig) == c
