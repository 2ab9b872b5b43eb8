"""Pacing simulated time against the wall clock: N× real time, or flat out."""

from __future__ import annotations

import logging
import time

import pytest

from services.sim.wire import Pacer


def test_at_4x_one_simulated_second_is_a_quarter_wall_second_away():
    pacer = Pacer(4.0, lag_warning_s=0.5)
    assert pacer.delay_s(1.0) == pytest.approx(0.25, abs=0.05)
    assert pacer.delay_s(0.0) == 0.0  # already past: no wait


def test_speed_zero_never_waits_and_never_warns(caplog):
    pacer = Pacer(0.0, lag_warning_s=1e-6)
    with caplog.at_level(logging.WARNING):
        assert pacer.delay_s(1e6) == 0.0
    assert not caplog.records


def test_falling_behind_is_logged_with_the_speed_actually_reached(caplog):
    pacer = Pacer(1000.0, lag_warning_s=0.01)
    time.sleep(0.05)  # deliberate: wall time runs on, the pacer falls behind
    with caplog.at_level(logging.WARNING):
        assert pacer.delay_s(1.0) == 0.0  # 1 s simulated in 50 ms: 20x, not 1000x
        pacer.delay_s(1.0)  # warned at most once per 10 s
    (record,) = caplog.records
    assert "cannot keep up with 1000.0x" in record.getMessage()
    assert pacer.achieved(1.0) < 1000.0
